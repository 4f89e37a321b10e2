//! `--shard I/N`: which inputs of a dataset one of N independent jobs takes.
//!
//! Input `r` (its relative path, `/`-separated, as UTF-8) belongs to shard
//! `u64_be(SHA-256(r)[0..8]) mod N`. The rule depends on nothing but the input's own name, so a
//! shard keeps its inputs as the dataset grows, every input is in exactly one of the N shards,
//! and any tool can compute it (Python: `int.from_bytes(hashlib.sha256(r.encode()).digest()[:8],
//! "big") % n`).

use std::fmt;
use std::str::FromStr;

use sha2::{Digest as _, Sha256};

/// Shard `index` of `count` (0-based).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// This shard (`0 ≤ index < count`).
    pub index: u64,
    /// How many shards cover the dataset.
    pub count: u64,
}

/// The shard of `count` that the input named `relative` belongs to.
#[must_use]
pub fn shard_of(relative: &str, count: u64) -> u64 {
    let digest = Sha256::digest(relative.as_bytes());
    let mut first = [0_u8; 8];
    first.copy_from_slice(&digest[..8]);
    u64::from_be_bytes(first) % count.max(1)
}

impl Shard {
    /// Whether the input named `relative` is in this shard.
    #[must_use]
    pub fn contains(&self, relative: &str) -> bool {
        shard_of(relative, self.count) == self.index
    }

    /// The part of a file name that tells this shard's files apart: `shard-0-of-4`.
    #[must_use]
    pub fn file_tag(&self) -> String {
        format!("shard-{}-of-{}", self.index, self.count)
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl FromStr for Shard {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        let usage = || format!("{text:?}: a shard is I/N, 0 ≤ I < N (0-based), such as 0/4");
        let (index, count) = text.split_once('/').ok_or_else(usage)?;
        let index: u64 = index.trim().parse().map_err(|_| usage())?;
        let count: u64 = count.trim().parse().map_err(|_| usage())?;
        if count == 0 || index >= count {
            return Err(usage());
        }
        Ok(Self { index, count })
    }
}

#[cfg(test)]
mod tests {
    use super::{Shard, shard_of};

    #[test]
    fn shards_parse_cover_every_input_once_and_do_not_move_as_the_dataset_grows() {
        assert_eq!("1/4".parse::<Shard>(), Ok(Shard { index: 1, count: 4 }));
        for bad in ["4/4", "1/0", "-1/4", "1", "a/b", "1/4/2"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
        let names: Vec<String> = (0..400).map(|i| format!("task_{i}/demo_{i}.npz")).collect();
        let shards: Vec<Shard> = (0..4).map(|index| Shard { index, count: 4 }).collect();
        let mut sizes = [0_usize; 4];
        for name in &names {
            let owners: Vec<&Shard> = shards.iter().filter(|s| s.contains(name)).collect();
            assert_eq!(owners.len(), 1, "{name}");
            sizes[usize::try_from(owners[0].index).unwrap()] += 1;
        }
        // Spread: each of 4 shards gets a fair part of 400 names (binomial, far from 0 or all).
        assert!(sizes.iter().all(|&n| (60..=140).contains(&n)), "{sizes:?}");
        // The rule is SHA-256's first 8 bytes, big-endian (the documented value for "a").
        assert_eq!(shard_of("a", u64::MAX), 0xca97_8112_ca1b_bdca);
        assert_eq!(shard_of("a", 7), 0xca97_8112_ca1b_bdca % 7);
    }
}
