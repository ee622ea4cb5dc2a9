//! A bounded reader over a VDB file, held in memory or read from disk a
//! window at a time. Every read is checked against the bytes left before
//! anything is allocated, so no length in the file can ask for more memory
//! than the file has bytes.

use std::fs::File;
use std::io::{Read, Seek, SeekFrom};

pub type R<T> = std::result::Result<T, String>;

/// Bytes read from a file at once (and the most a window holds).
const WINDOW: usize = 1 << 18;

enum Inner<'a> {
    Mem(&'a [u8]),
    File {
        f: File,
        /// Bytes `at..at + win.len()` of the file.
        win: Vec<u8>,
        at: u64,
        /// For a single read larger than a window.
        big: Vec<u8>,
    },
}

pub struct Src<'a> {
    inner: Inner<'a>,
    pos: u64,
    len: u64,
}

impl<'a> Src<'a> {
    pub fn mem(b: &'a [u8]) -> Self {
        Src {
            inner: Inner::Mem(b),
            pos: 0,
            len: b.len() as u64,
        }
    }

    pub fn file(f: File) -> std::io::Result<Src<'static>> {
        let len = f.metadata()?.len();
        Ok(Src {
            inner: Inner::File {
                f,
                win: Vec::new(),
                at: 0,
                big: Vec::new(),
            },
            pos: 0,
            len,
        })
    }

    pub fn pos(&self) -> u64 {
        self.pos
    }

    pub fn len(&self) -> u64 {
        self.len
    }

    pub fn left(&self) -> u64 {
        self.len - self.pos
    }

    /// Fail unless `n` more bytes are there.
    pub fn need(&self, n: u64, what: &str) -> R<()> {
        if n > self.left() {
            return Err(format!(
                "{what} needs {n} bytes at offset {}, only {} left (truncated file?)",
                self.pos,
                self.left()
            ));
        }
        Ok(())
    }

    /// The next `n` bytes.
    pub fn take(&mut self, n: u64, what: &str) -> R<&[u8]> {
        self.need(n, what)?;
        let (p, n) = (self.pos, n as usize);
        self.pos += n as u64;
        match &mut self.inner {
            Inner::Mem(b) => Ok(&b[p as usize..p as usize + n]),
            Inner::File { f, win, at, big } => {
                let io = |e: std::io::Error| format!("{what}: read error at offset {p}: {e}");
                if n > WINDOW {
                    big.resize(n, 0);
                    f.seek(SeekFrom::Start(p)).map_err(io)?;
                    f.read_exact(big).map_err(io)?;
                    return Ok(&big[..]);
                }
                if p < *at || p + n as u64 > *at + win.len() as u64 {
                    let m = (WINDOW as u64).min(self.len - p) as usize;
                    win.resize(m, 0);
                    f.seek(SeekFrom::Start(p)).map_err(io)?;
                    f.read_exact(win).map_err(io)?;
                    *at = p;
                }
                let o = (p - *at) as usize;
                Ok(&win[o..o + n])
            }
        }
    }

    pub fn skip(&mut self, n: u64, what: &str) -> R<()> {
        self.need(n, what)?;
        self.pos += n;
        Ok(())
    }

    pub fn seek(&mut self, pos: u64, what: &str) -> R<()> {
        if pos > self.len {
            return Err(format!(
                "{what} offset {pos} is past the end ({} bytes)",
                self.len
            ));
        }
        self.pos = pos;
        Ok(())
    }

    pub fn u8(&mut self, w: &str) -> R<u8> {
        Ok(self.take(1, w)?[0])
    }

    pub fn u32(&mut self, w: &str) -> R<u32> {
        Ok(u32::from_le_bytes(self.take(4, w)?.try_into().unwrap()))
    }

    pub fn i32(&mut self, w: &str) -> R<i32> {
        Ok(self.u32(w)? as i32)
    }

    pub fn u64(&mut self, w: &str) -> R<u64> {
        Ok(u64::from_le_bytes(self.take(8, w)?.try_into().unwrap()))
    }

    pub fn f64(&mut self, w: &str) -> R<f64> {
        Ok(f64::from_le_bytes(self.take(8, w)?.try_into().unwrap()))
    }

    pub fn vec3i(&mut self, w: &str) -> R<[i32; 3]> {
        Ok([self.i32(w)?, self.i32(w)?, self.i32(w)?])
    }

    pub fn vec3d(&mut self, w: &str) -> R<[f64; 3]> {
        Ok([self.f64(w)?, self.f64(w)?, self.f64(w)?])
    }

    /// OpenVDB's string: u32 length, then the bytes.
    pub fn string(&mut self, w: &str) -> R<String> {
        let n = self.u32(w)?;
        Ok(String::from_utf8_lossy(self.take(n as u64, w)?).into_owned())
    }

    /// A node mask of `bits` bits (util/NodeMasks.h: 64-bit words, LSB first).
    pub fn mask_into(&mut self, out: &mut Vec<u64>, bits: usize, w: &str) -> R<()> {
        let raw = self.take(bits as u64 / 8, w)?;
        out.clear();
        out.extend(
            raw.chunks_exact(8)
                .map(|c| u64::from_le_bytes(c.try_into().unwrap())),
        );
        Ok(())
    }

    pub fn leaf_mask(&mut self, w: &str) -> R<[u64; 8]> {
        let raw = self.take(64, w)?;
        Ok(std::array::from_fn(|i| {
            u64::from_le_bytes(raw[8 * i..8 * i + 8].try_into().unwrap())
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn file_windows_read_the_same_bytes_as_memory() {
        let bytes: Vec<u8> = (0..(3 * WINDOW + 777))
            .map(|i| (i * 31 % 251) as u8)
            .collect();
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("b");
        std::fs::write(&p, &bytes).unwrap();
        let mut m = Src::mem(&bytes);
        let mut f = Src::file(File::open(&p).unwrap()).unwrap();
        for (seek, n) in [
            (0, 10),
            (5, WINDOW as u64 - 3),
            (WINDOW as u64 - 2, 9),
            (1, WINDOW as u64 + 5),
            (3 * WINDOW as u64, 777),
        ] {
            m.seek(seek, "t").unwrap();
            f.seek(seek, "t").unwrap();
            assert_eq!(m.take(n, "t").unwrap(), f.take(n, "t").unwrap());
        }
        assert!(f.take(1, "t").is_err() && m.take(1, "t").is_err());
        assert!(f.seek(bytes.len() as u64 + 1, "t").is_err());
    }
}
