//! Subfields read on first use: a field too large to hold decodes each
//! subfield from its file when a look-up first asks for it, into a cache
//! bounded by a memory budget that drops the least recently used (a clock)
//! when it is full. A built field, and a loaded one that fits, hold every
//! subfield as before; both are read through [`SubRef`].

use super::rims::{bands_at, RimBands, RimMap};
use super::specular::{Half3, Slots};
use super::subfield::Subfield;
use std::ops::Deref;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, OnceLock, RwLock};

/// One subfield as a field read on first use holds it: the subfield, its
/// specular slots and radiance (stored in the same block of the file), and
/// its rim bits (derived on first use, dropped with it).
#[derive(Debug, Default)]
pub struct SubfieldData {
    /// The subfield.
    pub sub: Subfield,
    /// Which of its T-intersections have specular radiance, and where.
    pub slots: Slots,
    /// Its specular radiance, one value per slot.
    pub specular: Vec<Half3>,
    rims: OnceLock<RimMap>,
}

impl SubfieldData {
    /// A decoded subfield with its specular slots and radiance.
    pub fn new(sub: Subfield, slots: Slots, specular: Vec<Half3>) -> Self {
        SubfieldData {
            sub,
            slots,
            specular,
            rims: OnceLock::new(),
        }
    }

    /// Bytes it occupies once its rims are found: its arrays, slots,
    /// specular radiance and what its rims are expected to take
    /// ([`RimMap::expected_bytes`]).
    pub fn bytes(&self) -> u64 {
        let arrays: usize = self.sub.byte_parts().iter().sum();
        arrays as u64
            + self.slots.bytes() as u64
            + 6 * self.specular.len() as u64
            + RimMap::expected_bytes(self.sub.cols, self.sub.rows, self.sub.len() as u64)
    }

    /// The rim bands of stored ray `(i, j)` (see [`super::Rims`]), found
    /// from `surfaces` on first use.
    #[inline]
    pub fn rim_bands(&self, surfaces: &[u32], i: i32, j: i32) -> RimBands {
        bands_at(&self.rims, &self.sub, surfaces, i, j)
    }
}

/// Where a field read on first use finds its subfields (its file).
pub trait SubfieldSource: Send + Sync {
    /// Reads, decodes and checks subfield `k`, or says what is wrong,
    /// naming the file and the subfield.
    fn read(&self, k: usize) -> Result<SubfieldData, String>;
}

/// What is known of a stored subfield without decoding it: its rectangle,
/// its T-intersection count and its bytes once decoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SubfieldHead {
    /// First cell column of the stored rectangle.
    pub i0: i32,
    /// First cell row.
    pub j0: i32,
    /// Columns stored.
    pub cols: u32,
    /// Rows stored.
    pub rows: u32,
    /// T-intersections.
    pub len: u32,
    /// Bytes it occupies decoded ([`SubfieldData::bytes`]).
    pub bytes: u64,
}

/// A subfield held, or read through the cache: what a look-up reads a
/// subfield through ([`crate::field::FieldGeometry::subfield`]). Holding it
/// keeps a cached subfield alive while it is read.
#[derive(Debug, Clone)]
pub enum SubRef<'a> {
    /// One of the subfields held in memory (a build, a field that fits).
    Held(&'a Subfield),
    /// One read from the file, shared with the cache.
    Read(Arc<SubfieldData>),
}

impl Deref for SubRef<'_> {
    type Target = Subfield;
    #[inline(always)]
    fn deref(&self) -> &Subfield {
        match self {
            SubRef::Held(sub) => sub,
            SubRef::Read(data) => &data.sub,
        }
    }
}

impl SubRef<'_> {
    /// The subfield with its specular radiance and rims, where it was read
    /// from the file (`None` for a subfield held in memory, whose radiance
    /// is the field's).
    #[inline]
    pub fn data(&self) -> Option<&SubfieldData> {
        match self {
            SubRef::Held(_) => None,
            SubRef::Read(data) => Some(data),
        }
    }
}

/// What the cache has done so far.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CacheStats {
    /// Subfields in the field.
    pub subfields: usize,
    /// Subfields decoded at least once.
    pub distinct: usize,
    /// Decodes (a subfield dropped and asked for again is decoded again).
    pub decodes: u64,
    /// Subfields dropped to keep within the budget.
    pub evictions: u64,
    /// Bytes of the subfields the cache holds now.
    pub held: u64,
    /// The most bytes it has held.
    pub peak: u64,
    /// Its budget in bytes.
    pub budget: u64,
}

/// The subfields of a field read from its file on first use, held in a
/// cache of at most `budget` bytes (besides the subfields being read at
/// that moment, which a look-up keeps alive until it is done).
pub struct LazySubfields {
    source: Box<dyn SubfieldSource>,
    /// Per subfield, its rectangle, count and bytes once decoded (measured
    /// when it was checked on load).
    heads: Vec<SubfieldHead>,
    budget: u64,
    entries: Vec<RwLock<Option<Arc<SubfieldData>>>>,
    /// The clock's reference bits: set on use, cleared as the hand passes.
    used: Vec<AtomicBool>,
    /// Whether each subfield was ever decoded.
    seen: Vec<AtomicBool>,
    clock: Mutex<Clock>,
    decodes: AtomicU64,
    evictions: AtomicU64,
    peak: AtomicU64,
    error: OnceLock<String>,
    empty: Arc<SubfieldData>,
}

#[derive(Debug, Default)]
struct Clock {
    hand: usize,
    held: u64,
}

impl std::fmt::Debug for LazySubfields {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LazySubfields")
            .field("stats", &self.stats())
            .finish_non_exhaustive()
    }
}

impl LazySubfields {
    /// A cache of at most `budget` bytes over the subfields `source` reads,
    /// `heads[k]` what is known of subfield `k`.
    pub fn new(source: Box<dyn SubfieldSource>, heads: Vec<SubfieldHead>, budget: u64) -> Self {
        let count = heads.len();
        LazySubfields {
            source,
            heads,
            budget,
            entries: (0..count).map(|_| RwLock::new(None)).collect(),
            used: (0..count).map(|_| AtomicBool::new(false)).collect(),
            seen: (0..count).map(|_| AtomicBool::new(false)).collect(),
            clock: Mutex::new(Clock::default()),
            decodes: AtomicU64::new(0),
            evictions: AtomicU64::new(0),
            peak: AtomicU64::new(0),
            error: OnceLock::new(),
            empty: Arc::new(SubfieldData::default()),
        }
    }

    /// Number of subfields.
    pub fn len(&self) -> usize {
        self.heads.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.heads.is_empty()
    }

    /// What is known of each subfield without decoding it.
    pub fn heads(&self) -> &[SubfieldHead] {
        &self.heads
    }

    /// Subfield `k`, decoded now if the cache does not hold it. A subfield
    /// that fails to read gives an empty one (no rays) and records the
    /// failure ([`Self::error`]) for the caller to report after the frame.
    #[inline]
    pub fn get(&self, k: usize) -> Arc<SubfieldData> {
        let held = self.entries[k]
            .read()
            .unwrap_or_else(|p| p.into_inner())
            .clone();
        match held {
            Some(data) => {
                if !self.used[k].load(Ordering::Relaxed) {
                    self.used[k].store(true, Ordering::Relaxed);
                }
                data
            }
            None => self.load(k),
        }
    }

    /// Decodes subfield `k` into the cache (one thread per subfield; others
    /// asking for it wait for that one), then drops others over the budget.
    fn load(&self, k: usize) -> Arc<SubfieldData> {
        let mut entry = self.entries[k].write().unwrap_or_else(|p| p.into_inner());
        if let Some(data) = entry.as_ref() {
            return data.clone();
        }
        let data = match self.source.read(k) {
            Ok(data) => Arc::new(data),
            Err(e) => {
                let _ = self.error.set(e);
                return self.empty.clone();
            }
        };
        *entry = Some(data.clone());
        drop(entry);
        self.decodes.fetch_add(1, Ordering::Relaxed);
        self.seen[k].store(true, Ordering::Relaxed);
        self.used[k].store(true, Ordering::Relaxed);
        self.admit(k);
        data
    }

    /// Counts subfield `k` in, then turns the clock until the cache is
    /// within its budget: a subfield used since the hand last passed is
    /// spared once (not on a third turn, which other threads' reads could
    /// otherwise outpace, setting the bits again as the hand clears them);
    /// `k` itself, and one being decoded or read at that instant, are never
    /// dropped.
    fn admit(&self, k: usize) {
        let mut clock = self.clock.lock().unwrap_or_else(|p| p.into_inner());
        clock.held += self.heads[k].bytes;
        self.peak.fetch_max(clock.held, Ordering::Relaxed);
        let count = self.entries.len();
        let mut steps = 0;
        while clock.held > self.budget && steps < 3 * count {
            let j = clock.hand;
            clock.hand = (j + 1) % count;
            steps += 1;
            let spared = steps <= 2 * count && self.used[j].swap(false, Ordering::Relaxed);
            if j == k || spared {
                continue;
            }
            if let Ok(mut entry) = self.entries[j].try_write() {
                if entry.take().is_some() {
                    clock.held -= self.heads[j].bytes;
                    self.evictions.fetch_add(1, Ordering::Relaxed);
                }
            }
        }
    }

    /// The first failure to read a subfield, if any (the file changed or
    /// became unreadable after it was checked on load).
    pub fn error(&self) -> Option<&str> {
        self.error.get().map(String::as_str)
    }

    /// What the cache has done so far.
    pub fn stats(&self) -> CacheStats {
        let held = self.clock.lock().map_or(0, |c| c.held);
        CacheStats {
            subfields: self.len(),
            distinct: self
                .seen
                .iter()
                .filter(|s| s.load(Ordering::Relaxed))
                .count(),
            decodes: self.decodes.load(Ordering::Relaxed),
            evictions: self.evictions.load(Ordering::Relaxed),
            held,
            peak: self.peak.load(Ordering::Relaxed),
            budget: self.budget,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Subfields of 100 T-intersections in one ray each, counting reads;
    /// subfield 3 fails to read.
    struct Fake(AtomicU64);

    impl SubfieldSource for Fake {
        fn read(&self, k: usize) -> Result<SubfieldData, String> {
            self.0.fetch_add(1, Ordering::Relaxed);
            if k == 3 {
                return Err(format!("f.vlf: damaged field file: subfield {k}: bad"));
            }
            let depth: Vec<u16> = (0..100).map(|q| q * 10).collect();
            let sub = Subfield::from_parts(
                (k as i32, 0, 1, 1),
                &[0, 100],
                depth,
                1.0,
                &[0; 100],
                vec![],
            );
            Ok(SubfieldData::new(sub, Slots::default(), vec![]))
        }
    }

    fn cache(budget: u64) -> LazySubfields {
        let head = SubfieldHead {
            bytes: 300,
            ..Default::default()
        };
        LazySubfields::new(Box::new(Fake(AtomicU64::new(0))), vec![head; 10], budget)
    }

    #[test]
    fn a_subfield_is_decoded_once_while_the_cache_holds_it() {
        let c = cache(10_000);
        for _ in 0..3 {
            for k in [0, 1, 2] {
                assert_eq!(c.get(k).sub.i0, k as i32);
            }
        }
        let s = c.stats();
        assert_eq!((s.decodes, s.distinct, s.evictions), (3, 3, 0));
        assert_eq!(s.held, 900);
    }

    /// With room for two subfields, reading five in turn keeps at most two
    /// (the budget holds) and decodes again what was dropped.
    #[test]
    fn the_cache_keeps_within_its_budget() {
        let c = cache(600);
        for _ in 0..2 {
            for k in [0, 1, 2, 4, 5] {
                assert_eq!(c.get(k).sub.i0, k as i32);
                assert!(c.stats().held <= 600, "{:?}", c.stats());
            }
        }
        let s = c.stats();
        assert!(s.peak <= 900 && s.evictions >= 8, "{s:?}");
        assert_eq!((s.decodes, s.distinct), (10, 5));
    }

    /// A subfield that fails to read is empty and its failure is kept,
    /// naming the file and the subfield.
    #[test]
    fn a_failed_read_is_reported_not_a_panic() {
        let c = cache(10_000);
        assert!(c.get(2).sub.ray(2, 0).is_some());
        assert!(c.error().is_none());
        let empty = c.get(3);
        assert!(empty.sub.is_empty() && empty.sub.ray(3, 0).is_none());
        assert_eq!(empty.rim_bands(&[0], 3, 0), 0);
        let e = c.error().expect("recorded");
        assert!(e.contains("f.vlf") && e.contains("subfield 3"), "{e}");
    }
}
