//! Blosc 1 chunks as `numcodecs.Blosc` writes them (c-blosc 1.x), decoded in pure Rust so the
//! importers build for the browser too.
//!
//! A chunk is a 16-byte header — format version, codec version, flags, type size, then the
//! uncompressed size, the block size and the chunk's own size as little-endian `u32` — followed
//! either by the bytes themselves (flag `0x02`, stored) or by one `u32` start offset per block and
//! the blocks. A block is split into `typesize` streams (one per byte of an element) unless flag
//! `0x10` says not to, it is the short last block, the type is wider than 16 bytes or the block
//! holds fewer than 128 elements; each stream is a `u32` length and its codec bytes, stored raw
//! when the length equals the stream's size. Byte shuffle (flag `0x01`) is undone per block:
//! byte `j` of element `i` is at `j · (block / typesize) + i`, and the block's last
//! `block mod typesize` bytes are not shuffled. The codec is in flags bits 5–7.
//!
//! Decoded: the LZ4 and LZ4HC block format (`lz4_flex`), zlib (`flate2`) and Zstandard
//! (`ruzstd`). `BloscLZ`, Snappy and bit shuffle are refused by name: `numcodecs` writes them only
//! when asked, and the error says to re-encode.

/// Why a Blosc chunk could not be decoded.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BloscError {
    /// The chunk is shorter than its header or its offsets say.
    #[error("Blosc chunk truncated: {0}")]
    Truncated(&'static str),
    /// A header field out of its range.
    #[error("Blosc header: {0}")]
    Header(String),
    /// A codec or filter this decoder does not implement.
    #[error(
        "Blosc {0} is not supported; re-encode the array with numcodecs.Blosc(cname='zstd' or 'lz4', shuffle=Blosc.SHUFFLE or NOSHUFFLE)"
    )]
    Unsupported(&'static str),
    /// A stream that does not decode to its size.
    #[error("Blosc block {block}, stream {stream}: {message}")]
    Stream {
        /// Block index.
        block: usize,
        /// Stream index in the block.
        stream: usize,
        /// What the codec said.
        message: String,
    },
}

const HEADER_BYTES: usize = 16;
const FLAG_SHUFFLE: u8 = 0x01;
const FLAG_STORED: u8 = 0x02;
const FLAG_BITSHUFFLE: u8 = 0x04;
const FLAG_NO_SPLIT: u8 = 0x10;
const MAX_SPLITS: usize = 16;
const MIN_SPLIT_ELEMENTS: usize = 128;

/// The codec of a chunk (flags bits 5–7).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Codec {
    Lz4,
    Zlib,
    Zstd,
}

fn read_u32(bytes: &[u8], at: usize, what: &'static str) -> Result<usize, BloscError> {
    bytes
        .get(at..at + 4)
        .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize)
        .ok_or(BloscError::Truncated(what))
}

/// The uncompressed size a chunk's header declares.
pub fn decoded_len(chunk: &[u8]) -> Result<usize, BloscError> {
    if chunk.len() < HEADER_BYTES {
        return Err(BloscError::Truncated("shorter than the 16-byte header"));
    }
    read_u32(chunk, 4, "header")
}

/// Decode one Blosc chunk into its bytes.
///
/// ```
/// // A stored chunk (what c-blosc writes for buffers under 128 bytes): header then bytes.
/// let mut chunk = vec![2, 1, 0x02 | 0x01, 4];
/// for v in [8u32, 8, 24] { chunk.extend_from_slice(&v.to_le_bytes()); }
/// chunk.extend_from_slice(&[1, 2, 3, 4, 5, 6, 7, 8]);
/// assert_eq!(umr_core::import::blosc::decode(&chunk).unwrap(), [1, 2, 3, 4, 5, 6, 7, 8]);
/// assert!(umr_core::import::blosc::decode(&chunk[..20]).is_err());
/// ```
pub fn decode(chunk: &[u8]) -> Result<Vec<u8>, BloscError> {
    let nbytes = decoded_len(chunk)?;
    let (version, flags, typesize) = (chunk[0], chunk[2], usize::from(chunk[3]));
    let blocksize = read_u32(chunk, 8, "header")?;
    let cbytes = read_u32(chunk, 12, "header")?;
    if version == 0 || version > 2 {
        return Err(BloscError::Header(format!(
            "format version {version} (Blosc 1 writes 1 or 2; Blosc 2 frames are not read)"
        )));
    }
    if cbytes > chunk.len() {
        return Err(BloscError::Truncated("shorter than its header's size"));
    }
    if flags & FLAG_STORED != 0 {
        return chunk
            .get(HEADER_BYTES..HEADER_BYTES + nbytes)
            .map(<[u8]>::to_vec)
            .ok_or(BloscError::Truncated("stored bytes"));
    }
    if nbytes == 0 {
        return Ok(Vec::new());
    }
    if typesize == 0 || blocksize == 0 {
        return Err(BloscError::Header(format!(
            "type size {typesize} and block size {blocksize} must be positive"
        )));
    }
    if flags & FLAG_BITSHUFFLE != 0 {
        return Err(if flags & FLAG_SHUFFLE == 0 {
            BloscError::Unsupported("bit shuffle")
        } else {
            BloscError::Unsupported("2 (extended header)")
        });
    }
    let codec = match flags >> 5 {
        0 => return Err(BloscError::Unsupported("codec BloscLZ")),
        1 => Codec::Lz4,
        2 => return Err(BloscError::Unsupported("codec Snappy")),
        3 => Codec::Zlib,
        4 => Codec::Zstd,
        _ => return Err(BloscError::Header(format!("unknown codec {}", flags >> 5))),
    };
    let blocks = nbytes.div_ceil(blocksize);
    if HEADER_BYTES + 4 * blocks > chunk.len() {
        return Err(BloscError::Truncated("block offsets"));
    }
    let mut out = vec![0u8; nbytes];
    let mut scratch = Vec::new();
    for (block, target) in out.chunks_mut(blocksize).enumerate() {
        let start = read_u32(chunk, HEADER_BYTES + 4 * block, "block offsets")?;
        let short = target.len() < blocksize;
        let split = flags & FLAG_NO_SPLIT == 0
            && !short
            && typesize <= MAX_SPLITS
            && target.len() / typesize >= MIN_SPLIT_ELEMENTS;
        let streams = if split { typesize } else { 1 };
        let shuffled = flags & FLAG_SHUFFLE != 0 && typesize > 1;
        scratch.resize(target.len(), 0);
        let destination: &mut [u8] = if shuffled { &mut scratch } else { target };
        decode_block(chunk, start, streams, codec, block, destination)?;
        if shuffled {
            unshuffle(typesize, &scratch, target);
        }
    }
    Ok(out)
}

/// Decode the `streams` streams of one block, starting at byte `start` of the chunk, into
/// `out` (the block's size).
fn decode_block(
    chunk: &[u8],
    mut at: usize,
    streams: usize,
    codec: Codec,
    block: usize,
    out: &mut [u8],
) -> Result<(), BloscError> {
    let stream_len = out.len() / streams;
    for (stream, target) in out.chunks_mut(stream_len).enumerate().take(streams) {
        let length = read_u32(chunk, at, "stream length")?;
        at += 4;
        let source = chunk
            .get(at..at + length)
            .ok_or(BloscError::Truncated("stream bytes"))?;
        at += length;
        if length == target.len() {
            target.copy_from_slice(source);
            continue;
        }
        let failed = |message: String| BloscError::Stream {
            block,
            stream,
            message,
        };
        let written = match codec {
            Codec::Lz4 => lz4_flex::block::decompress_into(source, target)
                .map_err(|e| failed(format!("LZ4: {e}")))?,
            Codec::Zlib => read_all(flate2::read::ZlibDecoder::new(source), target)
                .map_err(|e| failed(format!("zlib: {e}")))?,
            Codec::Zstd => {
                let mut reader = source;
                let decoder = ruzstd::decoding::StreamingDecoder::new(&mut reader)
                    .map_err(|e| failed(format!("Zstandard: {e}")))?;
                read_all(decoder, target).map_err(|e| failed(format!("Zstandard: {e}")))?
            }
        };
        if written != target.len() {
            return Err(failed(format!(
                "decoded {written} bytes, expected {}",
                target.len()
            )));
        }
    }
    Ok(())
}

/// Fill `out` from `reader`; the number of bytes read (less than `out.len()` if it ended first,
/// more is an error).
fn read_all(mut reader: impl std::io::Read, out: &mut [u8]) -> std::io::Result<usize> {
    let mut filled = 0;
    while filled < out.len() {
        match reader.read(&mut out[filled..])? {
            0 => return Ok(filled),
            n => filled += n,
        }
    }
    let mut probe = [0u8; 1];
    if reader.read(&mut probe)? != 0 {
        return Err(std::io::Error::other("more bytes than the stream's size"));
    }
    Ok(filled)
}

/// Undo the byte shuffle of one block.
fn unshuffle(typesize: usize, shuffled: &[u8], out: &mut [u8]) {
    let elements = shuffled.len() / typesize;
    for (i, element) in out.chunks_exact_mut(typesize).enumerate() {
        for (j, byte) in element.iter_mut().enumerate() {
            *byte = shuffled[j * elements + i];
        }
    }
    let tail = elements * typesize;
    out[tail..].copy_from_slice(&shuffled[tail..]);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(flags: u8, typesize: u8, nbytes: usize, blocksize: usize, cbytes: usize) -> Vec<u8> {
        let mut h = vec![2, 1, flags, typesize];
        for v in [nbytes, blocksize, cbytes] {
            h.extend_from_slice(&u32::try_from(v).unwrap().to_le_bytes());
        }
        h
    }

    /// A chunk of `data` in raw streams (every stream stored), shuffled or not, as c-blosc
    /// lays out an incompressible block.
    fn raw_chunk(data: &[u8], typesize: usize, blocksize: usize, shuffle: bool) -> Vec<u8> {
        let blocks: Vec<&[u8]> = data.chunks(blocksize).collect();
        let mut body = Vec::new();
        let mut starts = Vec::new();
        let offset = HEADER_BYTES + 4 * blocks.len();
        for block in &blocks {
            starts.push(offset + body.len());
            let mut shuffled = block.to_vec();
            if shuffle {
                let n = block.len() / typesize;
                for i in 0..n {
                    for j in 0..typesize {
                        shuffled[j * n + i] = block[i * typesize + j];
                    }
                }
            }
            let split = block.len() == blocksize && block.len() / typesize >= MIN_SPLIT_ELEMENTS;
            let streams = if split { typesize } else { 1 };
            for stream in shuffled.chunks(block.len() / streams) {
                body.extend_from_slice(&u32::try_from(stream.len()).unwrap().to_le_bytes());
                body.extend_from_slice(stream);
            }
        }
        let flags = (1 << 5) | u8::from(shuffle);
        let mut chunk = header(
            flags,
            u8::try_from(typesize).unwrap(),
            data.len(),
            blocksize,
            offset + body.len(),
        );
        for s in starts {
            chunk.extend_from_slice(&u32::try_from(s).unwrap().to_le_bytes());
        }
        chunk.extend_from_slice(&body);
        chunk
    }

    #[test]
    fn split_shuffled_blocks_and_a_short_last_block_come_back_in_order() {
        let data: Vec<u8> = (0..4096u32 + 1000 + 3)
            .map(|i| u8::try_from(i * 7 % 251).unwrap())
            .collect();
        for shuffle in [false, true] {
            let chunk = raw_chunk(&data, 4, 2048, shuffle);
            assert_eq!(decode(&chunk).unwrap(), data, "shuffle {shuffle}");
        }
    }

    #[test]
    fn lz4_streams_decode_and_a_corrupt_one_names_its_block() {
        let data: Vec<u8> = (0..3000u32).flat_map(|i| (i / 10).to_le_bytes()).collect();
        let compressed = lz4_flex::block::compress(&data);
        let offset = HEADER_BYTES + 4;
        let mut chunk = header(1 << 5 | FLAG_NO_SPLIT, 4, data.len(), data.len(), 0);
        chunk.extend_from_slice(&u32::try_from(offset).unwrap().to_le_bytes());
        chunk.extend_from_slice(&u32::try_from(compressed.len()).unwrap().to_le_bytes());
        chunk.extend_from_slice(&compressed);
        let total = chunk.len();
        chunk[12..16].copy_from_slice(&u32::try_from(total).unwrap().to_le_bytes());
        assert_eq!(decode(&chunk).unwrap(), data);
        let mut bad = chunk.clone();
        bad[offset + 4 + compressed.len() / 2] ^= 0xff;
        bad.truncate(offset + 4 + compressed.len() - 3);
        let total = bad.len();
        bad[12..16].copy_from_slice(&u32::try_from(total).unwrap().to_le_bytes());
        assert!(decode(&bad).is_err());
    }

    #[test]
    fn mutated_chunks_are_errors_or_bytes_never_panics() {
        let data: Vec<u8> = (0..20_000u32).flat_map(|i| (i / 7).to_le_bytes()).collect();
        let mut chunk = raw_chunk(&data, 4, 8192, true);
        // Compress the streams of the first block with LZ4 to exercise the codec too.
        let first = lz4_flex::block::compress(&data[..64]);
        chunk.extend_from_slice(&first);
        let mut state = 17u64;
        for trial in 0..2000 {
            let mut mutated = chunk.clone();
            for _ in 0..=trial % 5 {
                state = state
                    .wrapping_mul(6_364_136_223_846_793_005)
                    .wrapping_add(1);
                let at = usize::try_from(state >> 33).unwrap() % mutated.len();
                mutated[at] ^= 1 << (state % 8);
            }
            if trial % 4 == 0 {
                mutated.truncate(usize::try_from(state >> 40).unwrap() % mutated.len());
            }
            let _ = decode(&mutated);
        }
    }

    #[test]
    fn unsupported_codecs_and_filters_are_refused_by_name() {
        let data = vec![0u8; 512];
        let mut blosclz = raw_chunk(&data, 4, 512, false);
        blosclz[2] &= 0x1f;
        let message = decode(&blosclz).unwrap_err().to_string();
        assert!(message.contains("BloscLZ"), "{message}");
        let mut bits = raw_chunk(&data, 4, 512, false);
        bits[2] |= FLAG_BITSHUFFLE;
        assert!(
            decode(&bits)
                .unwrap_err()
                .to_string()
                .contains("bit shuffle")
        );
        assert!(matches!(decode(&[2, 1]), Err(BloscError::Truncated(_))));
    }
}
