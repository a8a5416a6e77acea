//! A look inside a network file before Burn loads it.
//!
//! Burn's `NamedMpkFileRecorder` panics on a record whose structure differs from the module
//! (a network of another depth) and reports a truncated file as a format change. So before a
//! checkpoint's `actor.mpk` or `critic.mpk` is handed to Burn, [`tensor_shapes`] walks the
//! MessagePack document with bounds checks on every length (a corrupted size field cannot make
//! it allocate or read past the end) and lists every tensor in it, in file order: its shape,
//! its element type and where its values lie ([`tensors`]). [`check_f32_tensors`] then holds
//! each to what Burn will read: f32 values, exactly as many bytes as its shape has elements
//! (Burn indexes a shorter buffer out of bounds), and, where asked, finite.

use rmp::Marker;
use std::ops::Range;

/// One tensor of a record: a map with the keys `shape`, `dtype` and `bytes`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TensorEntry {
    /// Its shape.
    pub shape: Vec<usize>,
    /// Its element type as the record names it (`F32`, …; `None` if absent or not a name).
    pub dtype: Option<String>,
    /// Where its values lie in the file (`None` if absent or not a binary).
    pub bytes: Option<Range<usize>>,
}

/// Deeper nesting than this is not a network record (a population MLP's record is ~6 deep).
const MAX_DEPTH: usize = 64;

/// The shapes of the tensors in a named-MessagePack Burn record: every array stored under a
/// key `shape`, in the order they appear. An error says why the bytes are not such a record.
pub fn tensor_shapes(bytes: &[u8]) -> Result<Vec<Vec<usize>>, String> {
    Ok(tensors(bytes)?.into_iter().map(|t| t.shape).collect())
}

/// Every tensor of a named-MessagePack Burn record, in file order (see [`TensorEntry`]).
pub fn tensors(bytes: &[u8]) -> Result<Vec<TensorEntry>, String> {
    let mut w = Walker {
        buf: bytes,
        pos: 0,
        tensors: Vec::new(),
    };
    w.value(0)?;
    if w.pos != bytes.len() {
        return Err(format!(
            "{} bytes of garbage after the record",
            bytes.len() - w.pos
        ));
    }
    Ok(w.tensors)
}

/// Check the tensors of a record (`bytes`, listed by [`tensors`]) as Burn's f32 loader needs
/// them: each of element type `F32` with 4 bytes per element of its shape, and, when `finite`,
/// no NaN or infinity among its values. `Err` names the tensor (its position) and what is wrong.
pub fn check_f32_tensors(
    bytes: &[u8],
    entries: &[TensorEntry],
    finite: bool,
) -> Result<(), String> {
    for (i, t) in entries.iter().enumerate() {
        if t.dtype.as_deref() != Some("F32") {
            return Err(format!(
                "tensor {i} ({:?}) is of type {}, not F32",
                t.shape,
                t.dtype.as_deref().unwrap_or("(none)")
            ));
        }
        let Some(range) = &t.bytes else {
            return Err(format!("tensor {i} ({:?}) has no values", t.shape));
        };
        let want = t
            .shape
            .iter()
            .try_fold(4usize, |n, &d| n.checked_mul(d))
            .ok_or_else(|| format!("tensor {i}: shape {:?} is too large", t.shape))?;
        if range.len() != want {
            return Err(format!(
                "tensor {i} ({:?}) holds {} bytes, its shape needs {want}",
                t.shape,
                range.len()
            ));
        }
        if finite
            && let Some(k) = bytes[range.clone()]
                .chunks_exact(4)
                .position(|c| !f32::from_le_bytes([c[0], c[1], c[2], c[3]]).is_finite())
        {
            return Err(format!(
                "tensor {i} ({:?}) holds a value that is not finite at element {k}",
                t.shape
            ));
        }
    }
    Ok(())
}

struct Walker<'a> {
    buf: &'a [u8],
    pos: usize,
    tensors: Vec<TensorEntry>,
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

    /// A tensor's shape: an array of sizes.
    fn shape(&mut self) -> Result<Vec<usize>, String> {
        let m = Marker::from_u8(self.take(1)?[0]);
        let len = match m {
            Marker::FixArray(n) => usize::from(n),
            Marker::Array16 => self.count(2, 1)?,
            Marker::Array32 => self.count(4, 1)?,
            _ => return Err("corrupt: a tensor shape that is not sizes".into()),
        };
        let mut shape = Vec::with_capacity(len);
        for _ in 0..len {
            match self.integer()? {
                Some(d) if (0..=i128::from(u32::MAX)).contains(&d) => shape.push(d as usize),
                _ => return Err("corrupt: a tensor shape that is not sizes".into()),
            }
        }
        Ok(shape)
    }

    /// Where a binary value's bytes lie, if the next value is one (else it is walked).
    fn binary(&mut self, depth: usize) -> Result<Option<Range<usize>>, String> {
        let n = match Marker::from_u8(self.buf.get(self.pos).copied().unwrap_or(0xc1)) {
            Marker::Bin8 => 1,
            Marker::Bin16 => 2,
            Marker::Bin32 => 4,
            _ => {
                self.value(depth)?;
                return Ok(None);
            }
        };
        self.take(1)?;
        let len = self.count(n, 1)?;
        let start = self.pos;
        self.take(len)?;
        Ok(Some(start..start + len))
    }

    /// Walk one value.
    fn value(&mut self, depth: usize) -> Result<(), String> {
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
                self.take(len.saturating_add(1))?;
            }
            Marker::FixArray(_) | Marker::Array16 | Marker::Array32 => {
                let len = match m {
                    Marker::FixArray(n) => usize::from(n),
                    Marker::Array16 => self.count(2, 1)?,
                    _ => self.count(4, 1)?,
                };
                for _ in 0..len {
                    self.value(depth + 1)?;
                }
            }
            Marker::FixMap(_) | Marker::Map16 | Marker::Map32 => {
                let len = match m {
                    Marker::FixMap(n) => usize::from(n),
                    Marker::Map16 => self.count(2, 2)?,
                    _ => self.count(4, 2)?,
                };
                let (mut shape, mut dtype, mut bytes) = (None, None, None);
                for _ in 0..len {
                    let key = match self.string()? {
                        Some(k) => Some(k.to_string()),
                        None => {
                            self.value(depth + 1)?;
                            None
                        }
                    };
                    match key.as_deref() {
                        Some("shape") => shape = Some(self.shape()?),
                        Some("dtype") => match self.string()? {
                            Some(d) => dtype = Some(d.to_string()),
                            None => self.value(depth + 1)?,
                        },
                        Some("bytes") => bytes = self.binary(depth + 1)?,
                        _ => self.value(depth + 1)?,
                    }
                }
                if let Some(shape) = shape {
                    self.tensors.push(TensorEntry {
                        shape,
                        dtype,
                        bytes,
                    });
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

    /// `{"t": {"bytes": bin(values), "shape": shape, "dtype": dtype}}`.
    fn record(values: &[u8], shape: &[u8], dtype: &str) -> Vec<u8> {
        let mut doc = vec![0x81, 0xa1, b't', 0x83];
        doc.extend([0xa5, b'b', b'y', b't', b'e', b's', 0xc4, values.len() as u8]);
        doc.extend(values);
        doc.extend([0xa5, b's', b'h', b'a', b'p', b'e', 0x90 | shape.len() as u8]);
        doc.extend(shape);
        doc.extend([0xa5, b'd', b't', b'y', b'p', b'e', 0xa0 | dtype.len() as u8]);
        doc.extend(dtype.as_bytes());
        doc
    }

    #[test]
    fn tensors_are_held_to_their_type_length_and_finite_values() {
        let f32s = |v: &[f32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
        let check = |doc: &[u8], finite: bool| {
            let t = tensors(doc).unwrap();
            check_f32_tensors(doc, &t, finite)
        };
        let good = record(&f32s(&[1.0, -2.0, 0.5, 3.0]), &[2, 2], "F32");
        let t = tensors(&good).unwrap();
        assert_eq!(t.len(), 1);
        assert_eq!(
            (t[0].shape.clone(), t[0].dtype.as_deref()),
            (vec![2, 2], Some("F32"))
        );
        assert_eq!(t[0].bytes.as_ref().map(|r| r.len()), Some(16));
        check(&good, true).unwrap();
        // fewer bytes than the shape holds: Burn would index past the end
        let short = record(&f32s(&[1.0, 2.0, 3.0]), &[2, 2], "F32");
        assert!(
            check(&short, true)
                .unwrap_err()
                .contains("holds 12 bytes, its shape needs 16")
        );
        // another element type: the bytes would be reinterpreted
        for dtype in ["I64", "F64", "F16"] {
            let other = record(&f32s(&[1.0, 2.0, 3.0, 4.0]), &[2, 2], dtype);
            let err = check(&other, true).unwrap_err();
            assert!(err.contains(&format!("of type {dtype}, not F32")), "{err}");
        }
        // values that are not finite, refused where asked
        for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            let doc = record(&f32s(&[1.0, bad, 0.0, 0.0]), &[2, 2], "F32");
            assert!(
                check(&doc, true)
                    .unwrap_err()
                    .contains("not finite at element 1")
            );
            check(&doc, false).unwrap();
        }
    }
}
