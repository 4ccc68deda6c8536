//! A raster image inside an SVG: an RGB PNG as a `data:` URI. The heat maps are one image
//! instead of thousands of rectangles, so no renderer shows seams between cells.
//!
//! Hand-written (about 60 lines, tested against the standards' check values) because the
//! plotting crate's own bitmap path pulls in a whole image library for one uncompressed PNG.

/// CRC-32 (ISO 3309, as PNG chunks use it).
fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = 0xFFFF_FFFFu32;
    for &b in bytes {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

/// Adler-32 (RFC 1950, the zlib stream's check).
fn adler32(bytes: &[u8]) -> u32 {
    let (mut a, mut b) = (1u32, 0u32);
    for &x in bytes {
        a = (a + u32::from(x)) % 65_521;
        b = (b + a) % 65_521;
    }
    (b << 16) | a
}

/// A zlib stream of `data` in stored (uncompressed) deflate blocks.
fn zlib_stored(data: &[u8]) -> Vec<u8> {
    let mut out = vec![0x78, 0x01];
    let blocks: Vec<&[u8]> = if data.is_empty() {
        vec![&[]]
    } else {
        data.chunks(65_535).collect()
    };
    for (k, block) in blocks.iter().enumerate() {
        out.push(u8::from(k + 1 == blocks.len()));
        let len = block.len() as u16;
        out.extend_from_slice(&len.to_le_bytes());
        out.extend_from_slice(&(!len).to_le_bytes());
        out.extend_from_slice(block);
    }
    out.extend_from_slice(&adler32(data).to_be_bytes());
    out
}

/// An 8-bit RGB PNG of `width x height` pixels, row by row from the top.
pub fn png_rgb(width: u32, height: u32, rgb: &[u8]) -> Vec<u8> {
    debug_assert_eq!(rgb.len(), (width * height * 3) as usize);
    let mut raw = Vec::with_capacity(rgb.len() + height as usize);
    for row in rgb.chunks((width * 3).max(1) as usize) {
        raw.push(0); // filter type None
        raw.extend_from_slice(row);
    }
    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut chunk = |kind: &[u8; 4], data: &[u8]| {
        png.extend_from_slice(&(data.len() as u32).to_be_bytes());
        let mut body = kind.to_vec();
        body.extend_from_slice(data);
        png.extend_from_slice(&body);
        png.extend_from_slice(&crc32(&body).to_be_bytes());
    };
    let mut header = Vec::new();
    header.extend_from_slice(&width.to_be_bytes());
    header.extend_from_slice(&height.to_be_bytes());
    header.extend_from_slice(&[8, 2, 0, 0, 0]); // 8 bits, RGB, deflate, no filter, no interlace
    chunk(b"IHDR", &header);
    chunk(b"IDAT", &zlib_stored(&raw));
    chunk(b"IEND", &[]);
    png
}

/// Standard base64 (RFC 4648) with padding.
pub fn base64(bytes: &[u8]) -> String {
    const ABC: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for group in bytes.chunks(3) {
        let n = group
            .iter()
            .enumerate()
            .fold(0u32, |n, (k, &b)| n | u32::from(b) << (16 - 8 * k));
        for k in 0..4 {
            if k <= group.len() {
                out.push(ABC[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

/// An SVG `<image>` of an RGB raster stretched over the pixel rectangle `(x, y, w, h)`, each
/// raster pixel drawn as a sharp cell.
pub fn svg_image(width: u32, height: u32, rgb: &[u8], rect: (f64, f64, f64, f64)) -> String {
    let (x, y, w, h) = rect;
    format!(
        "<image x=\"{x:.2}\" y=\"{y:.2}\" width=\"{w:.2}\" height=\"{h:.2}\" preserveAspectRatio=\"none\" style=\"image-rendering:pixelated;image-rendering:crisp-edges\" href=\"data:image/png;base64,{}\"/>\n",
        base64(&png_rgb(width, height, rgb))
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checks_and_encoding_match_the_standards_check_values() {
        // CRC-32 and Adler-32 check values of "123456789" and "Wikipedia".
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(adler32(b"Wikipedia"), 0x11E6_0398);
        // RFC 4648 test vectors.
        for (plain, coded) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(plain.as_bytes()), coded);
        }
    }

    #[test]
    fn a_png_has_its_signature_header_and_stored_pixels() {
        let rgb: Vec<u8> = (0..2 * 3 * 3).map(|k| k as u8).collect();
        let png = png_rgb(2, 3, &rgb);
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
        assert_eq!(&png[12..16], b"IHDR");
        assert_eq!(u32::from_be_bytes(png[16..20].try_into().unwrap()), 2);
        assert_eq!(u32::from_be_bytes(png[20..24].try_into().unwrap()), 3);
        // The IDAT's stored block holds each row behind its filter byte, unchanged.
        let idat = png.windows(4).position(|w| w == b"IDAT").unwrap() + 4;
        let block = &png[idat + 2 + 5..idat + 2 + 5 + 3 * 7];
        assert_eq!(&block[..7], &[0, 0, 1, 2, 3, 4, 5]);
        // A block longer than 65535 bytes is split, each block's length and its complement.
        let z = zlib_stored(&vec![7u8; 70_000]);
        assert_eq!((z[2], u16::from_le_bytes([z[3], z[4]])), (0, 65_535));
        assert_eq!(u16::from_le_bytes([z[5], z[6]]), !65_535u16);
        let second = 2 + 5 + 65_535;
        assert_eq!(
            (
                z[second],
                u16::from_le_bytes([z[second + 1], z[second + 2]])
            ),
            (1, 4_465)
        );
    }
}
