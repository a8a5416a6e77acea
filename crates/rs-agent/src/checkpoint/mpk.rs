//! A look inside a network file before Burn loads it.
//!
//! Burn's `NamedMpkFileRecorder` panics on a record whose structure differs from the module
//! (a network of another depth) and reports a truncated file as a format change. So before a
//! checkpoint's `actor.mpk` or `critic.mpk` is handed to Burn, [`tensor_shapes`] walks the
//! MessagePack document with bounds checks on every length (a corrupted size field cannot make
//! it allocate or read past the end) and lists the shape of every tensor in it, in file order.
//! The caller compares that list with the shapes its configuration implies.

use rmp::Marker;

/// Deeper nesting than this is not a network record (a population MLP's record is ~6 deep).
const MAX_DEPTH: usize = 64;

/// The shapes of the tensors in a named-MessagePack Burn record: every array stored under a
/// key `shape`, in the order they appear. An error says why the bytes are not such a record.
pub fn tensor_shapes(bytes: &[u8]) -> Result<Vec<Vec<usize>>, String> {
    let mut w = Walker {
        buf: bytes,
        pos: 0,
        shapes: Vec::new(),
    };
    w.value(0, false)?;
    if w.pos != bytes.len() {
        return Err(format!(
            "{} bytes of garbage after the record",
            bytes.len() - w.pos
        ));
    }
    Ok(w.shapes)
}

struct Walker<'a> {
    buf: &'a [u8],
    pos: usize,
    shapes: Vec<Vec<usize>>,
}

impl Walker<'_> {
    fn take(&mut self, n: usize) -> Result<&[u8], String> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|&e| e <= self.buf.len())
            .ok_or_else(|| format!("truncated: {n} bytes wanted at byte {}", self.pos))?;
        let s = &self.buf[self.pos..end];
        self.pos = end;
        Ok(s)
    }

    fn uint(&mut self, n: usize) -> Result<u64, String> {
        Ok(self
            .take(n)?
            .iter()
            .fold(0u64, |acc, &b| (acc << 8) | u64::from(b)))
    }

    /// A count of items, each at least one byte: more than the bytes left is corrupt.
    fn count(&mut self, n: usize, per_item: usize) -> Result<usize, String> {
        let len = self.uint(n)? as usize;
        if len.saturating_mul(per_item) > self.buf.len() - self.pos {
            return Err(format!(
                "corrupt: a length of {len} at byte {} runs past the end of the file",
                self.pos
            ));
        }
        Ok(len)
    }

    /// An integer value, if the next value is one.
    fn integer(&mut self) -> Result<Option<i128>, String> {
        let m = Marker::from_u8(self.take(1)?[0]);
        Ok(Some(match m {
            Marker::FixPos(v) => i128::from(v),
            Marker::FixNeg(v) => i128::from(v),
            Marker::U8 => i128::from(self.uint(1)?),
            Marker::U16 => i128::from(self.uint(2)?),
            Marker::U32 => i128::from(self.uint(4)?),
            Marker::U64 => i128::from(self.uint(8)?),
            Marker::I8 => i128::from(self.uint(1)? as u8 as i8),
            Marker::I16 => i128::from(self.uint(2)? as u16 as i16),
            Marker::I32 => i128::from(self.uint(4)? as u32 as i32),
            Marker::I64 => i128::from(self.uint(8)? as i64),
            _ => {
                self.pos -= 1;
                return Ok(None);
            }
        }))
    }

    fn string(&mut self) -> Result<Option<&str>, String> {
        let m = Marker::from_u8(self.take(1)?[0]);
        let len = match m {
            Marker::FixStr(n) => usize::from(n),
            Marker::Str8 => self.count(1, 1)?,
            Marker::Str16 => self.count(2, 1)?,
            Marker::Str32 => self.count(4, 1)?,
            _ => {
                self.pos -= 1;
                return Ok(None);
            }
        };
        let s = self.take(len)?;
        std::str::from_utf8(s)
            .map(Some)
            .map_err(|_| "corrupt: a string that is not UTF-8".to_string())
    }

    /// Walk one value; `is_shape`: it is stored under the key `shape`.
    fn value(&mut self, depth: usize, is_shape: bool) -> Result<(), String> {
        if depth > MAX_DEPTH {
            return Err("corrupt: nested too deeply".into());
        }
        if self.integer()?.is_some() || self.string()?.is_some() {
            return Ok(());
        }
        let m = Marker::from_u8(self.take(1)?[0]);
        match m {
            Marker::Null | Marker::True | Marker::False => {}
            Marker::F32 => drop(self.take(4)?),
            Marker::F64 => drop(self.take(8)?),
            Marker::Bin8 | Marker::Bin16 | Marker::Bin32 => {
                let n = match m {
                    Marker::Bin8 => 1,
                    Marker::Bin16 => 2,
                    _ => 4,
                };
                let len = self.count(n, 1)?;
                self.take(len)?;
            }
            Marker::FixExt1 => drop(self.take(2)?),
            Marker::FixExt2 => drop(self.take(3)?),
            Marker::FixExt4 => drop(self.take(5)?),
            Marker::FixExt8 => drop(self.take(9)?),
            Marker::FixExt16 => drop(self.take(17)?),
            Marker::Ext8 | Marker::Ext16 | Marker::Ext32 => {
                let n = match m {
                    Marker::Ext8 => 1,
                    Marker::Ext16 => 2,
                    _ => 4,
                };
                let len = self.count(n, 1)?;
                self.take(len + 1)?;
            }
            Marker::FixArray(_) | Marker::Array16 | Marker::Array32 => {
                let len = match m {
                    Marker::FixArray(n) => usize::from(n),
                    Marker::Array16 => self.count(2, 1)?,
                    _ => self.count(4, 1)?,
                };
                if is_shape {
                    let mut shape = Vec::with_capacity(len);
                    for _ in 0..len {
                        match self.integer()? {
                            Some(d) if (0..=i128::from(u32::MAX)).contains(&d) => {
                                shape.push(d as usize)
                            }
                            _ => return Err("corrupt: a tensor shape that is not sizes".into()),
                        }
                    }
                    self.shapes.push(shape);
                } else {
                    for _ in 0..len {
                        self.value(depth + 1, false)?;
                    }
                }
            }
            Marker::FixMap(_) | Marker::Map16 | Marker::Map32 => {
                let len = match m {
                    Marker::FixMap(n) => usize::from(n),
                    Marker::Map16 => self.count(2, 2)?,
                    _ => self.count(4, 2)?,
                };
                for _ in 0..len {
                    let key_is_shape = match self.string()? {
                        Some(k) => k == "shape",
                        None => {
                            self.value(depth + 1, false)?;
                            false
                        }
                    };
                    self.value(depth + 1, key_is_shape)?;
                }
            }
            Marker::Reserved => return Err("corrupt: a reserved MessagePack byte".into()),
            _ => unreachable!("integers and strings are handled above"),
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_shapes_and_refuses_truncation_and_huge_lengths() {
        // {"a": {"shape": [2, 3], "bytes": bin(4)}, "b": [{"shape": [7]}]}
        let mut doc = vec![0x82, 0xa1, b'a', 0x82];
        doc.extend([0xa5, b's', b'h', b'a', b'p', b'e', 0x92, 0x02, 0x03]);
        doc.extend([0xa5, b'b', b'y', b't', b'e', b's', 0xc4, 0x04, 1, 2, 3, 4]);
        doc.extend([0xa1, b'b', 0x91, 0x81]);
        doc.extend([0xa5, b's', b'h', b'a', b'p', b'e', 0x91, 0x07]);
        assert_eq!(tensor_shapes(&doc).unwrap(), vec![vec![2, 3], vec![7]]);
        for cut in 0..doc.len() {
            assert!(tensor_shapes(&doc[..cut]).is_err(), "cut at {cut}");
        }
        // an array claiming 2^32 - 1 items in a 5-byte file
        let err = tensor_shapes(&[0xdd, 0xff, 0xff, 0xff, 0xff]).unwrap_err();
        assert!(err.contains("runs past the end"), "{err}");
        let mut extra = doc.clone();
        extra.push(0);
        assert!(tensor_shapes(&extra).unwrap_err().contains("garbage"));
    }
}
