//! Little-endian binary helpers for checkpoints (resumable runs).
//!
//! Every part of a checkpoint (agent, learner, environment, loop state) writes
//! itself with these; readers check lengths and fail with `InvalidData` rather than
//! panic on a truncated or corrupt file.

use std::io::{self, Read, Write};

/// An `InvalidData` error with `msg`.
pub fn invalid(msg: impl Into<String>) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidData, msg.into())
}

/// The tensors of the safetensors file `bytes`, whose metadata must hold every
/// entry of `ours` (a network's shape); else the error names the first key that
/// differs, `what` saying what the weights were meant for ("network").
pub fn read_weights<'a>(
    bytes: &'a [u8],
    ours: &std::collections::HashMap<String, String>,
    what: &str,
) -> io::Result<safetensors::SafeTensors<'a>> {
    let (_, md) =
        safetensors::SafeTensors::read_metadata(bytes).map_err(|e| invalid(e.to_string()))?;
    let theirs = md.metadata().clone().unwrap_or_default();
    let mut keys: Vec<&String> = ours.keys().collect();
    keys.sort();
    for key in keys {
        let got = theirs.get(key).map_or("(none)", String::as_str);
        if got != ours[key] {
            return Err(invalid(format!(
                "weights of another {what}: {key} is {got}, this one's is {}",
                ours[key]
            )));
        }
    }
    safetensors::SafeTensors::deserialize(bytes).map_err(|e| invalid(e.to_string()))
}

/// Writes a `u64`.
pub fn put_u64(w: &mut dyn Write, v: u64) -> io::Result<()> {
    w.write_all(&v.to_le_bytes())
}

/// Reads a `u64`.
pub fn get_u64(r: &mut dyn Read) -> io::Result<u64> {
    let mut b = [0u8; 8];
    r.read_exact(&mut b)?;
    Ok(u64::from_le_bytes(b))
}

/// Writes an `f64`.
pub fn put_f64(w: &mut dyn Write, v: f64) -> io::Result<()> {
    w.write_all(&v.to_le_bytes())
}

/// Reads an `f64`.
pub fn get_f64(r: &mut dyn Read) -> io::Result<f64> {
    Ok(f64::from_bits(get_u64(r)?))
}

/// Writes a length-prefixed byte string.
pub fn put_bytes(w: &mut dyn Write, v: &[u8]) -> io::Result<()> {
    put_u64(w, v.len() as u64)?;
    w.write_all(v)
}

/// Reads a length-prefixed byte string of at most `max` bytes.
pub fn get_bytes(r: &mut dyn Read, max: u64) -> io::Result<Vec<u8>> {
    let n = get_u64(r)?;
    if n > max {
        return Err(invalid(format!("a block of {n} bytes (at most {max})")));
    }
    let mut v = Vec::new();
    r.take(n).read_to_end(&mut v)?;
    if v.len() as u64 != n {
        return Err(io::ErrorKind::UnexpectedEof.into());
    }
    Ok(v)
}

/// Writes `v` as a count then raw little-endian `f32`s.
pub fn put_f32s(w: &mut dyn Write, v: &[f32]) -> io::Result<()> {
    put_u64(w, v.len() as u64)?;
    let bytes: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
    w.write_all(&bytes)
}

/// Reads `f32`s written by [`put_f32s`] into `out`, whose length must match.
pub fn get_f32s_into(r: &mut dyn Read, out: &mut [f32]) -> io::Result<()> {
    let n = get_u64(r)?;
    if n != out.len() as u64 {
        return Err(invalid(format!("{n} values where {} expected", out.len())));
    }
    let mut bytes = vec![0u8; 4 * out.len()];
    r.read_exact(&mut bytes)?;
    for (o, c) in out.iter_mut().zip(bytes.chunks_exact(4)) {
        *o = f32::from_le_bytes([c[0], c[1], c[2], c[3]]);
    }
    Ok(())
}

/// Writes `v` as a count then raw little-endian `f64`s.
pub fn put_f64s(w: &mut dyn Write, v: &[f64]) -> io::Result<()> {
    put_u64(w, v.len() as u64)?;
    let bytes: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
    w.write_all(&bytes)
}

/// Reads `f64`s written by [`put_f64s`] into `out`, whose length must match.
pub fn get_f64s_into(r: &mut dyn Read, out: &mut [f64]) -> io::Result<()> {
    let n = get_u64(r)?;
    if n != out.len() as u64 {
        return Err(invalid(format!("{n} values where {} expected", out.len())));
    }
    let mut bytes = vec![0u8; 8 * out.len()];
    r.read_exact(&mut bytes)?;
    for (o, c) in out.iter_mut().zip(bytes.chunks_exact(8)) {
        *o = f64::from_le_bytes(c.try_into().expect("8 bytes"));
    }
    Ok(())
}

/// Reads `f64`s written by [`put_f64s`], however many there are.
pub fn get_f64s(r: &mut dyn Read) -> io::Result<Vec<f64>> {
    read_values(r, 8).map(|b| {
        b.chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
            .collect()
    })
}

/// Reads `f32`s written by [`put_f32s`], however many there are.
pub fn get_f32s(r: &mut dyn Read) -> io::Result<Vec<f32>> {
    read_values(r, 4).map(|b| {
        b.chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes")))
            .collect()
    })
}

/// A count, then that many values of `size` bytes, read without trusting the
/// count for the allocation.
fn read_values(r: &mut dyn Read, size: u64) -> io::Result<Vec<u8>> {
    let n = get_u64(r)?;
    let want = n
        .checked_mul(size)
        .ok_or_else(|| invalid(format!("a count of {n} values")))?;
    let mut bytes = Vec::new();
    r.take(want).read_to_end(&mut bytes)?;
    if bytes.len() as u64 != want {
        return Err(io::ErrorKind::UnexpectedEof.into());
    }
    Ok(bytes)
}

/// Writes `v` as length-prefixed JSON.
pub fn put_json<T: serde::Serialize>(w: &mut dyn Write, v: &T) -> io::Result<()> {
    let s = serde_json::to_vec(v).map_err(io::Error::other)?;
    put_bytes(w, &s)
}

/// Reads length-prefixed JSON written by [`put_json`].
pub fn get_json<T: serde::de::DeserializeOwned>(r: &mut dyn Read) -> io::Result<T> {
    let b = get_bytes(r, 1 << 30)?;
    serde_json::from_slice(&b).map_err(|e| invalid(e.to_string()))
}

/// The error of a part that cannot be checkpointed.
pub fn unsupported(what: &str) -> io::Error {
    io::Error::new(
        io::ErrorKind::Unsupported,
        format!("{what} cannot be checkpointed"),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_truncation() {
        let mut w = Vec::new();
        put_u64(&mut w, 7).unwrap();
        put_f32s(&mut w, &[1.5, -2.0]).unwrap();
        put_f64s(&mut w, &[0.25]).unwrap();
        put_bytes(&mut w, b"abc").unwrap();
        let mut r = &w[..];
        assert_eq!(get_u64(&mut r).unwrap(), 7);
        let mut f = [0f32; 2];
        get_f32s_into(&mut r, &mut f).unwrap();
        assert_eq!(f, [1.5, -2.0]);
        let mut d = [0f64; 1];
        get_f64s_into(&mut r, &mut d).unwrap();
        assert_eq!(d, [0.25]);
        assert_eq!(get_bytes(&mut r, 10).unwrap(), b"abc");
        let mut short = &w[..w.len() - 1];
        get_u64(&mut short).unwrap();
        get_f32s_into(&mut short, &mut f).unwrap();
        get_f64s_into(&mut short, &mut d).unwrap();
        assert!(get_bytes(&mut short, 10).is_err());
    }
}
