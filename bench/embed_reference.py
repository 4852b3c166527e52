"""sentence-transformers' side of bench/embed-throughput.sh: embeds FILE (one text per line)
with the model folder MODEL_DIR in batches of BATCH and prints one JSON line of timings.

Usage: python embed_reference.py MODEL_DIR FILE BATCH
"""

import json
import os
import sys
import time

os.environ["HF_HUB_OFFLINE"] = "1"
started = time.perf_counter()
import torch
from sentence_transformers import SentenceTransformer

imported = time.perf_counter()
model_dir, path, batch = sys.argv[1], sys.argv[2], int(sys.argv[3])
texts = open(path, encoding="utf-8").read().splitlines()
model = SentenceTransformer(model_dir, device="cpu")
loaded = time.perf_counter()
vectors = model.encode(texts, batch_size=batch, convert_to_numpy=True)
embedded = time.perf_counter()
print(json.dumps({
    "impl": "sentence-transformers",
    "texts": len(texts),
    "dim": int(vectors.shape[1]),
    "texts_per_s": len(texts) / (embedded - loaded),
    "load_s": loaded - imported,
    "import_s": imported - started,
    "torch_threads": torch.get_num_threads(),
}))
