"""The fixed sentences whose sentence-transformers embeddings the Rust tests compare against.

Short goal names and questions of the kind the text-goal benchmarks command, the empty text,
Unicode (accents, Greek, CJK) and emoji, one text between 128 and 256 tokens (where the
model's own tokenizer.json would truncate but sentence-transformers does not) and one over
256 tokens (where sentence-transformers truncates).
"""

MEDIUM = " ".join(
    f"the robot visits room {i} and looks at the red mug on the wooden table" for i in range(10)
)
LONG = " ".join(
    f"step {i}: turn left, move forward past the blue sofa, and find the coca cola glass bottle"
    for i in range(20)
)

SENTENCES = [
    "coca cola glass bottle",
    "honey bunches of oats",
    "tapatio hot sauce",
    "What color is the sofa in the living room?",
    "Is there a mug on the kitchen counter?",
    "",
    "Café crème brûlée, naïve façade – “quoted” text",
    "Ελληνικά γράμματα and 日本語のテキスト",
    "🤖 the robot picks up the 🍎 apple 👍",
    MEDIUM,
    LONG,
]
