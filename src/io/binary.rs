//! The little-endian binary layout of checkpoints: numbers as their IEEE bits, strings and
//! lists with their lengths, options behind a 0/1 flag. A [`Reader`] refuses a length that
//! runs past the end or a flag that is neither 0 nor 1, so damage is reported, never a huge
//! allocation or a panic.

use crate::dim::Vector;

/// FNV-1a, 64 bits: detects a changed or truncated file (not a security check).
pub fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

pub struct Writer(pub Vec<u8>);

impl Writer {
    pub fn u32(&mut self, v: u32) {
        self.0.extend(v.to_le_bytes());
    }
    pub fn u64(&mut self, v: u64) {
        self.0.extend(v.to_le_bytes());
    }
    pub fn f64(&mut self, v: f64) {
        self.u64(v.to_bits());
    }
    pub fn str(&mut self, s: &str) {
        self.bytes(s.as_bytes());
    }
    pub fn bytes(&mut self, b: &[u8]) {
        self.u64(b.len() as u64);
        self.0.extend(b);
    }
    pub fn vector<V: Vector>(&mut self, v: V) {
        for a in 0..V::D {
            self.f64(v.get(a));
        }
    }
    pub fn list<T>(&mut self, items: &[T], mut each: impl FnMut(&mut Self, &T)) {
        self.u64(items.len() as u64);
        for x in items {
            each(self, x);
        }
    }
    pub fn opt<T>(&mut self, v: &Option<T>, each: impl FnOnce(&mut Self, &T)) {
        match v {
            None => self.u64(0),
            Some(x) => {
                self.u64(1);
                each(self, x);
            }
        }
    }
}

pub struct Reader<'a> {
    pub bytes: &'a [u8],
    pub pos: usize,
}

impl Reader<'_> {
    fn take(&mut self, n: usize) -> Result<&[u8], String> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|&e| e <= self.bytes.len())
            .ok_or("damaged: cut short")?;
        let out = &self.bytes[self.pos..end];
        self.pos = end;
        Ok(out)
    }
    pub fn u32(&mut self) -> Result<u32, String> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into().expect("4")))
    }
    pub fn u64(&mut self) -> Result<u64, String> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().expect("8")))
    }
    pub fn f64(&mut self) -> Result<f64, String> {
        self.u64().map(f64::from_bits)
    }
    fn len(&mut self) -> Result<usize, String> {
        let n = self.u64()?;
        // Every item takes at least one byte: a longer list is damage, not a huge allocation.
        usize::try_from(n)
            .ok()
            .filter(|&n| n <= self.bytes.len() - self.pos)
            .ok_or_else(|| "damaged: a length runs past the end".to_string())
    }
    pub fn str(&mut self) -> Result<String, String> {
        String::from_utf8(self.bytes()?).map_err(|_| "damaged: text is not UTF-8".into())
    }
    pub fn bytes(&mut self) -> Result<Vec<u8>, String> {
        let n = self.len()?;
        Ok(self.take(n)?.to_vec())
    }
    pub fn vector<V: Vector>(&mut self) -> Result<V, String> {
        let mut v = V::ZERO;
        for a in 0..V::D {
            v.set(a, self.f64()?);
        }
        Ok(v)
    }
    pub fn list<T>(
        &mut self,
        mut each: impl FnMut(&mut Self) -> Result<T, String>,
    ) -> Result<Vec<T>, String> {
        let n = self.len()?;
        (0..n).map(|_| each(self)).collect()
    }
    pub fn opt<T>(
        &mut self,
        each: impl FnOnce(&mut Self) -> Result<T, String>,
    ) -> Result<Option<T>, String> {
        match self.u64()? {
            0 => Ok(None),
            1 => each(self).map(Some),
            _ => Err("damaged: a flag is neither 0 nor 1".into()),
        }
    }
}
