"""A tiny randomly initialised BERT in the file layout of all-MiniLM-L6-v2, with golden vectors.

Usage: python make_tiny_bert.py OUT_DIR

Writes config.json, tokenizer.json and model.safetensors (hidden 32, 2 layers, 4 heads, a
vocabulary of the golden sentences' words), and golden.json: the sentence-transformers
embeddings of the golden sentences with mean pooling, L2 normalisation and max_seq_length 256.
Like the real model's, its tokenizer.json says truncate and pad to 128, so the Rust tests check
that pigoal-text overrides it. Needs torch, transformers and sentence-transformers.
"""

import json
import os
import string
import sys

os.environ["HF_HUB_OFFLINE"] = "1"

import sentence_transformers
import torch
import transformers
from sentence_transformers import SentenceTransformer, models
from tokenizers import Tokenizer
from tokenizers.decoders import WordPiece as WordPieceDecoder
from tokenizers.models import WordPiece
from tokenizers.normalizers import BertNormalizer
from tokenizers.pre_tokenizers import BertPreTokenizer
from tokenizers.processors import TemplateProcessing
from transformers import BertConfig, BertModel

from golden_sentences import SENTENCES

HIDDEN = 32


def vocabulary() -> list[str]:
    words = sorted(
        {w for s in SENTENCES for w in "".join(c if c.isalnum() else " " for c in s.lower()).split()}
    )
    chars = list(string.ascii_lowercase + string.digits + string.punctuation)
    vocab = ["[PAD]", "[UNK]", "[CLS]", "[SEP]", "[MASK]"] + chars
    vocab += ["##" + c for c in string.ascii_lowercase + string.digits]
    return vocab + [w for w in words if w not in vocab]


def save_tokenizer(out: str, vocab: list[str]) -> Tokenizer:
    """A BERT WordPiece tokenizer over `vocab`, saved as the real model's tokenizer.json is."""
    tokenizer = Tokenizer(WordPiece({t: i for i, t in enumerate(vocab)}, unk_token="[UNK]"))
    tokenizer.add_special_tokens(vocab[:5])
    tokenizer.normalizer = BertNormalizer(lowercase=True)
    tokenizer.pre_tokenizer = BertPreTokenizer()
    tokenizer.post_processor = TemplateProcessing(
        single="[CLS] $A [SEP]",
        pair="[CLS] $A [SEP] $B:1 [SEP]:1",
        special_tokens=[("[CLS]", 2), ("[SEP]", 3)],
    )
    tokenizer.decoder = WordPieceDecoder()
    # As in all-MiniLM-L6-v2's own tokenizer.json, which sentence-transformers overrides.
    tokenizer.enable_truncation(max_length=128)
    tokenizer.enable_padding(length=128, pad_id=0, pad_token="[PAD]")
    tokenizer.save(os.path.join(out, "tokenizer.json"))
    return tokenizer


def main(out: str) -> None:
    os.makedirs(out, exist_ok=True)
    vocab = vocabulary()
    tokenizer = save_tokenizer(out, vocab)
    tokenizer.no_padding()
    tokenizer.no_truncation()
    torch.manual_seed(0)
    config = BertConfig(
        vocab_size=len(vocab),
        hidden_size=HIDDEN,
        num_hidden_layers=2,
        num_attention_heads=4,
        intermediate_size=64,
        max_position_embeddings=512,
        hidden_act="gelu",
        pad_token_id=0,
    )
    BertModel(config, add_pooling_layer=False).eval().save_pretrained(out, safe_serialization=True)
    for extra in ("generation_config.json",):
        if os.path.exists(os.path.join(out, extra)):
            os.remove(os.path.join(out, extra))
    encoder = SentenceTransformer(
        modules=[
            models.Transformer(out, max_seq_length=256),
            models.Pooling(HIDDEN, pooling_mode="mean"),
            models.Normalize(),
        ],
        device="cpu",
    )
    vectors = encoder.encode(SENTENCES, batch_size=64, convert_to_numpy=True)
    tokens = [len(encoder.tokenizer(s)["input_ids"]) for s in SENTENCES]
    for s in SENTENCES:  # sentence-transformers must tokenise as the saved tokenizer.json does
        assert encoder.tokenizer(s)["input_ids"] == tokenizer.encode(s).ids, s
    golden = {
        "model": "tiny random BERT (make_tiny_bert.py, torch seed 0)",
        "made_with": {
            "sentence_transformers": sentence_transformers.__version__,
            "transformers": transformers.__version__,
            "torch": torch.__version__,
        },
        "max_seq_length": 256,
        "sentences": SENTENCES,
        "untruncated_tokens": tokens,
        "embeddings": vectors.tolist(),
    }
    with open(os.path.join(out, "golden.json"), "w", encoding="utf-8") as f:
        json.dump(golden, f, ensure_ascii=False)
    sizes = {f: os.path.getsize(os.path.join(out, f)) for f in sorted(os.listdir(out))}
    print(f"vocabulary {len(vocab)}, tokens {tokens}, files {sizes}")


if __name__ == "__main__":
    main(*sys.argv[1:])
