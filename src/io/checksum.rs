//! FNV-1a, 64-bit: a small, dependency-free hash for topology identity and file checksums.

#[derive(Debug, Clone, Copy)]
pub struct Fnv64(u64);

impl Default for Fnv64 {
    fn default() -> Self {
        Self::new()
    }
}

impl Fnv64 {
    pub fn new() -> Fnv64 {
        Fnv64(0xcbf2_9ce4_8422_2325)
    }

    pub fn write(&mut self, bytes: &[u8]) {
        let mut h = self.0;
        for &b in bytes {
            h ^= b as u64;
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
        self.0 = h;
    }

    pub fn finish(&self) -> u64 {
        self.0
    }
}

/// Hash of a whole byte slice.
pub fn fnv64(bytes: &[u8]) -> u64 {
    let mut h = Fnv64::new();
    h.write(bytes);
    h.finish()
}

/// A fast checksum for large files: FNV-1a-style multiply over 8-byte words in four
/// independent lanes (so the multiplies overlap), folded with the length and the tail. Any
/// change confined to one word is always detected (xor, then multiply by an odd constant, is a
/// bijection); it guards against damage, not against tampering.
pub fn words64(bytes: &[u8]) -> u64 {
    let mut h = Words64::new();
    h.update(bytes);
    h.finish()
}

/// [`words64`] fed piece by piece (same result however the bytes are split).
#[derive(Debug, Clone)]
pub struct Words64 {
    lanes: [u64; 4],
    carry: [u8; 32],
    carried: usize,
    len: u64,
}

impl Default for Words64 {
    fn default() -> Self {
        Self::new()
    }
}

impl Words64 {
    pub fn new() -> Words64 {
        Words64 {
            lanes: [
                0xcbf2_9ce4_8422_2325,
                0x9e37_79b9_7f4a_7c15,
                0xc2b2_ae3d_27d4_eb4f,
                0x1656_67b1_9e37_79f9,
            ],
            carry: [0; 32],
            carried: 0,
            len: 0,
        }
    }

    fn block(lanes: &mut [u64; 4], block: &[u8]) {
        const PRIME: u64 = 0x0000_0100_0000_01b3;
        for (lane, word) in lanes.iter_mut().zip(block.chunks_exact(8)) {
            let w = u64::from_le_bytes([
                word[0], word[1], word[2], word[3], word[4], word[5], word[6], word[7],
            ]);
            *lane = (*lane ^ w).wrapping_mul(PRIME);
        }
    }

    pub fn update(&mut self, mut bytes: &[u8]) {
        self.len += bytes.len() as u64;
        if self.carried > 0 {
            let n = (32 - self.carried).min(bytes.len());
            self.carry[self.carried..self.carried + n].copy_from_slice(&bytes[..n]);
            self.carried += n;
            bytes = &bytes[n..];
            if self.carried < 32 {
                return;
            }
            let carry = self.carry;
            Self::block(&mut self.lanes, &carry);
            self.carried = 0;
        }
        let mut blocks = bytes.chunks_exact(32);
        for block in &mut blocks {
            Self::block(&mut self.lanes, block);
        }
        let rest = blocks.remainder();
        self.carry[..rest.len()].copy_from_slice(rest);
        self.carried = rest.len();
    }

    pub fn finish(&self) -> u64 {
        let mut h = Fnv64(self.lanes[0]);
        for lane in &self.lanes[1..] {
            h.write(&lane.to_le_bytes());
        }
        h.write(&self.carry[..self.carried]);
        h.write(&self.len.to_le_bytes());
        h.finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn words64_sees_every_single_bit_flip_and_the_length() {
        let bytes: Vec<u8> = (0..100u32).map(|i| (i * 37 % 251) as u8).collect();
        let sum = words64(&bytes);
        for i in 0..bytes.len() {
            for bit in 0..8 {
                let mut b = bytes.clone();
                b[i] ^= 1 << bit;
                assert_ne!(words64(&b), sum, "byte {i} bit {bit}");
            }
        }
        assert_ne!(words64(&bytes[..99]), sum);
        assert_ne!(words64(&[0u8; 32]), words64(&[0u8; 64]));
        // Fed in pieces of any size, the same sum.
        for piece in [1, 5, 31, 32, 33, 64] {
            let mut h = Words64::new();
            bytes.chunks(piece).for_each(|c| h.update(c));
            assert_eq!(h.finish(), sum, "pieces of {piece}");
        }
    }
}
