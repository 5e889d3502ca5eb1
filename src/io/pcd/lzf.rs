//! The LZF decoder of `binary_compressed` data.

/// Decompresses LZF data (liblzf's raw format, which PCL's `binary_compressed` uses) into exactly
/// `out_len` bytes, or says why the data is corrupt.
///
/// Written by hand: LZF decoding is a few lines, the format is fixed, and no LZF crate is among the
/// project's dependencies. Each control byte is either a literal run (`000LLLLL`: copy L+1 bytes) or a
/// back-reference (`LLLooooo`, then an extra length byte when LLL = 7, then the low offset byte: copy
/// length+2 bytes from offset+1 bytes back in the output, possibly overlapping).
pub(super) fn lzf_decompress(input: &[u8], out_len: usize) -> std::result::Result<Vec<u8>, String> {
    let mut out = Vec::with_capacity(out_len);
    let mut ip = 0;
    let past_end =
        |at: usize| format!("LZF data ends inside the instruction at compressed byte {at} (truncated?)");
    let too_long = || format!("LZF data decompresses to more than the declared {out_len} bytes");
    while ip < input.len() {
        let at = ip;
        let ctrl = usize::from(input[ip]);
        ip += 1;
        if ctrl < 32 {
            let len = ctrl + 1;
            let lit = input.get(ip..ip + len).ok_or_else(|| past_end(at))?;
            if out.len() + len > out_len {
                return Err(too_long());
            }
            out.extend_from_slice(lit);
            ip += len;
        } else {
            let mut len = ctrl >> 5;
            if len == 7 {
                len += usize::from(*input.get(ip).ok_or_else(|| past_end(at))?);
                ip += 1;
            }
            let low = usize::from(*input.get(ip).ok_or_else(|| past_end(at))?);
            ip += 1;
            let back = ((ctrl & 0x1f) << 8) + low + 1;
            len += 2;
            if back > out.len() {
                return Err(format!(
                    "LZF back-reference at compressed byte {at} points {back} bytes back, before the start"
                ));
            }
            if out.len() + len > out_len {
                return Err(too_long());
            }
            let start = out.len() - back;
            if back >= len {
                out.extend_from_within(start..start + len);
            } else {
                // Overlapping copy: the run repeats the last `back` bytes.
                for k in 0..len {
                    out.push(out[start + k]);
                }
            }
        }
    }
    if out.len() != out_len {
        return Err(format!(
            "LZF data decompresses to {} bytes, the header declares {out_len}",
            out.len()
        ));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::super::tests::lzf_literals;
    use super::*;

    #[test]
    fn lzf_literals_and_back_references() {
        assert_eq!(lzf_decompress(&[2, b'a', b'b', b'c'], 3).unwrap(), b"abc");
        // Short back-reference, overlapping: 6 bytes from 3 back.
        assert_eq!(
            lzf_decompress(&[2, b'a', b'b', b'c', 0b100_00000, 2], 9).unwrap(),
            b"abcabcabc"
        );
        // Long back-reference: LLL = 7, extra 11 → 20 bytes from 1 back.
        assert_eq!(
            lzf_decompress(&[0, b'a', 0b111_00000, 11, 0], 21).unwrap(),
            vec![b'a'; 21]
        );
        // Offset with high bits: 300 bytes back.
        let mut input = lzf_literals(&(0..=255u8).chain(0..44).collect::<Vec<_>>());
        input.extend_from_slice(&[0b001_00001, 43]); // len 1+2 = 3, back = (1 << 8) + 43 + 1 = 300
        let out = lzf_decompress(&input, 303).unwrap();
        assert_eq!(&out[300..], &[0, 1, 2]);
    }

    #[test]
    fn lzf_corruption_is_reported() {
        assert!(lzf_decompress(&[5, 1, 2], 6).unwrap_err().contains("ends inside"));
        assert!(
            lzf_decompress(&[0b100_00000, 0], 6)
                .unwrap_err()
                .contains("before the start")
        );
        assert!(
            lzf_decompress(&[0, 1, 0b111_00000], 30)
                .unwrap_err()
                .contains("ends inside")
        );
        assert!(lzf_decompress(&[1, 1, 2], 1).unwrap_err().contains("more than"));
        assert!(
            lzf_decompress(&[1, 1, 2], 3)
                .unwrap_err()
                .contains("decompresses to 2")
        );
    }
}
