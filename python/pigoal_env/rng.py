"""The episode generator of pigoal, bit for bit: rand_chacha's ChaCha8Rng, seeded as
rand_core 0.10's ``seed_from_u64`` does, and rand 0.10's ``random_range`` for ranges that fit
in 32 bits. With it, an environment here draws the very goals and starts pigoal draws."""

_MASK32 = 0xFFFF_FFFF
_MASK64 = 0xFFFF_FFFF_FFFF_FFFF
_CONSTANTS = (0x6170_7865, 0x3320_646E, 0x7962_2D32, 0x6B20_6574)  # "expand 32-byte k"
_BUFFER_BLOCKS = 4  # rand_chacha refills four 16-word blocks at a time


def _pcg32(state):
    """rand_core's seed expander: the next state and one 32-bit output."""
    state = (state * 0x5851_F42D_4C95_7F2D + 0xA176_54E4_6FBE_17F3) & _MASK64
    xorshifted = (((state >> 18) ^ state) >> 27) & _MASK32
    rot = state >> 59
    return state, ((xorshifted >> rot) | (xorshifted << ((32 - rot) & 31))) & _MASK32


def _rotl(x, n):
    return ((x << n) | (x >> (32 - n))) & _MASK32


def _quarter(x, a, b, c, d):
    x[a] = (x[a] + x[b]) & _MASK32
    x[d] = _rotl(x[d] ^ x[a], 16)
    x[c] = (x[c] + x[d]) & _MASK32
    x[b] = _rotl(x[b] ^ x[c], 12)
    x[a] = (x[a] + x[b]) & _MASK32
    x[d] = _rotl(x[d] ^ x[a], 8)
    x[c] = (x[c] + x[d]) & _MASK32
    x[b] = _rotl(x[b] ^ x[c], 7)


class ChaCha8:
    """ChaCha with 8 rounds, a 64-bit block counter and a 64-bit stream, as rand_chacha's."""

    def __init__(self, seed, stream=0):
        state, key = seed & _MASK64, []
        for _ in range(8):
            state, word = _pcg32(state)
            key.append(word)
        self._key = key
        self._stream = stream & _MASK64
        self._counter = 0
        self._buffer = []
        self._index = 0

    def _block(self, counter):
        s = list(_CONSTANTS) + self._key + [
            counter & _MASK32, counter >> 32, self._stream & _MASK32, self._stream >> 32,
        ]
        x = list(s)
        for _ in range(4):  # 8 rounds: 4 column rounds, 4 diagonal rounds
            _quarter(x, 0, 4, 8, 12)
            _quarter(x, 1, 5, 9, 13)
            _quarter(x, 2, 6, 10, 14)
            _quarter(x, 3, 7, 11, 15)
            _quarter(x, 0, 5, 10, 15)
            _quarter(x, 1, 6, 11, 12)
            _quarter(x, 2, 7, 8, 13)
            _quarter(x, 3, 4, 9, 14)
        return [(a + b) & _MASK32 for a, b in zip(x, s)]

    def next_u32(self):
        if self._index >= len(self._buffer):
            self._buffer = []
            for i in range(_BUFFER_BLOCKS):
                self._buffer.extend(self._block((self._counter + i) & _MASK64))
            self._counter = (self._counter + _BUFFER_BLOCKS) & _MASK64
            self._index = 0
        word = self._buffer[self._index]
        self._index += 1
        return word

    def below(self, n):
        """A uniform integer in [0, n), n < 2**32, as rand 0.10's ``random_range(0..n)``
        (Canon's method with one extra draw, on 32-bit words)."""
        if not 0 < n <= _MASK32:
            raise ValueError(f"range 0..{n} is not supported (accepted: 1 to 2**32 - 1)")
        product = self.next_u32() * n
        result, low = product >> 32, product & _MASK32
        if low > ((1 << 32) - n):
            new_high = (self.next_u32() * n) >> 32
            if low + new_high > _MASK32:
                result += 1
        return result
