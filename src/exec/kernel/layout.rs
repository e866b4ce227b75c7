//! The layouts the kernels act on: the state's axes ([`Geometry`]), the blocks of a two-axis
//! sector map ([`SectorTable`]) and their offsets in a state ([`SectorOffsets`]).

/// Block structure of a two-axis sector map at cutoff `c`: block `k` holds the pairs
/// `(n_a, n_b)` with equal `n_a + n_b` (or `n_a - n_b`), listed by increasing `n_a`.
#[derive(Clone, Debug, PartialEq)]
pub struct SectorTable {
    pub c: usize,
    pub diff: bool,
    /// Per block: (first index into `pairs`, size, offset of the block's data).
    pub blocks: Vec<(usize, usize, usize)>,
    /// All `(n_a, n_b)` pairs, block after block (`c * c` of them).
    pub pairs: Vec<(usize, usize)>,
    /// Total stored entries (sum of squared block sizes).
    pub data_len: usize,
    /// Per block, the offset of its real columns in a real prepared layout (see
    /// `sector_real_prepare`): `size` columns of `size` rows padded to a multiple of 8.
    pub real_offs: Vec<usize>,
    /// Length of that layout in `f64`.
    pub real_len: usize,
}

impl SectorTable {
    pub fn new(c: usize, diff: bool) -> SectorTable {
        let mut blocks = Vec::new();
        let mut pairs = Vec::with_capacity(c * c);
        let mut off = 0;
        // Sum sectors N = 0..=2c-2; difference sectors D = -(c-1)..=c-1.
        for k in 0..(2 * c).saturating_sub(1) {
            let start = pairs.len();
            for na in 0..c {
                let nb = if diff {
                    // n_a - n_b = k - (c - 1)
                    let nb = na as isize - (k as isize - (c as isize - 1));
                    if nb < 0 || nb >= c as isize {
                        continue;
                    }
                    nb as usize
                } else {
                    if k < na || k - na >= c {
                        continue;
                    }
                    k - na
                };
                pairs.push((na, nb));
            }
            let size = pairs.len() - start;
            blocks.push((start, size, off));
            off += size * size;
        }
        let mut real_offs = Vec::with_capacity(blocks.len());
        let mut real_len = 0;
        for &(_, size, _) in &blocks {
            real_offs.push(real_len);
            real_len += size * size.div_ceil(8) * 8;
        }
        SectorTable {
            c,
            diff,
            blocks,
            pairs,
            data_len: off,
            real_offs,
            real_len,
        }
    }

    /// Offset into the block data of the entry `<out_a, out_b| T |in_a, in_b>`, if it lies
    /// in a block (entries outside are structurally zero).
    pub fn index(&self, out: (usize, usize), inp: (usize, usize)) -> Option<usize> {
        let key = |p: (usize, usize)| {
            if self.diff {
                p.0 as isize - p.1 as isize + self.c as isize - 1
            } else {
                (p.0 + p.1) as isize
            }
        };
        if key(out) != key(inp) {
            return None;
        }
        let &(start, size, data) = self.blocks.get(key(out) as usize)?;
        let row = self.pairs[start..start + size]
            .iter()
            .position(|&p| p == out)?;
        let col = self.pairs[start..start + size]
            .iter()
            .position(|&p| p == inp)?;
        Some(data + row * size + col)
    }
}

/// Geometry of the vector a kernel acts on.
#[derive(Clone, Debug, PartialEq)]
pub struct Geometry {
    pub c: usize,
    /// Number of virtual axes (`M` pure, `2M` mixed).
    pub axes: usize,
    pub len: usize,
}

impl Geometry {
    pub fn new(c: usize, axes: usize) -> Geometry {
        Geometry {
            c,
            axes,
            len: c.pow(axes as u32),
        }
    }

    pub fn stride(&self, axis: usize) -> usize {
        self.c.pow((self.axes - 1 - axis) as u32)
    }
}

/// Precomputed offsets for a sector kernel on axes (a, b): `bases` are the flat offsets of
/// all elements with `n_a = n_b = 0`, `elem[i]` the offset of `pairs[i]` from a base.
#[derive(Clone, Debug, PartialEq)]
pub struct SectorOffsets {
    pub bases: Vec<usize>,
    pub elem: Vec<usize>,
    /// Strides of axes `a` and `b` (the second mode's number operator acts along `b`).
    pub stride_a: usize,
    pub stride_b: usize,
}

impl SectorOffsets {
    pub fn new(g: &Geometry, a: usize, b: usize, table: &SectorTable) -> SectorOffsets {
        let (sa, sb) = (g.stride(a), g.stride(b));
        let bases = (0..g.len)
            .filter(|&i| (i / sa) % g.c == 0 && (i / sb) % g.c == 0)
            .collect();
        let elem = table
            .pairs
            .iter()
            .map(|&(na, nb)| na * sa + nb * sb)
            .collect();
        SectorOffsets {
            bases,
            elem,
            stride_a: sa,
            stride_b: sb,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::SectorTable;
    use crate::sim::gates::{SectorKind, SectorTable as SimTable};

    /// The catalogue's builders write sector data by the reference simulator's table
    /// (`sim::gates::SectorTable`) and the kernels read it by this one: the two must agree
    /// on every offset.
    #[test]
    fn kernel_and_catalogue_sector_layouts_agree() {
        for c in 1..8 {
            for (diff, kind) in [(false, SectorKind::Sum), (true, SectorKind::Diff)] {
                let (ours, theirs) = (SectorTable::new(c, diff), SimTable::new(kind, c));
                assert_eq!(ours.data_len, theirs.total);
                for m in 0..c {
                    for n in 0..c {
                        for p in 0..c {
                            for q in 0..c {
                                assert_eq!(
                                    ours.index((m, n), (p, q)),
                                    theirs.index(m, n, p, q),
                                    "c {c} diff {diff} <{m} {n}|{p} {q}>"
                                );
                            }
                        }
                    }
                }
            }
        }
    }
}
