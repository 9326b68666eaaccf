//! Structure-of-arrays particle storage.
//!
//! One `Vec` per field, indexed by storage index. Storage order is an implementation detail (it may
//! be re-sorted for locality, and particles appear and vanish in split/merge); a particle's identity
//! is its `tag`, unique and never reused. Everything that must not depend on storage order — noise,
//! hashes, split/merge choices — goes through tags.

/// Unique, never-reused particle identity.
pub type Tag = u64;

/// What a particle is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Kind {
    /// Fluid particle: integrated.
    #[default]
    Fluid,
    /// Frozen wall particle: in density sums, never integrated.
    Wall,
}

/// The particle store.
#[derive(Debug, Clone, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Particles {
    /// Unique tags.
    pub tag: Vec<Tag>,
    /// Kind (fluid or wall).
    pub kind: Vec<Kind>,
    /// Positions (inside the box along periodic axes).
    pub pos: Vec<[f64; 3]>,
    /// Velocities.
    pub vel: Vec<[f64; 3]>,
    /// Masses m_i.
    pub mass: Vec<f64>,
    /// Solute mass fractions φ_i.
    pub phi: Vec<f64>,
    /// Smoothing lengths h_i.
    pub h: Vec<f64>,
    /// Mass densities ρ_i (Eq. (3)), filled by the density pass.
    pub rho: Vec<f64>,
    /// Number densities ν_i (Eq. (34)), filled by the density pass.
    pub nu: Vec<f64>,
    /// Index of the lattice the particle came from (its wall, for wall particles).
    pub group: Vec<u32>,
    next_tag: Tag,
}

/// The data of one new particle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NewParticle {
    /// Kind.
    pub kind: Kind,
    /// Position.
    pub pos: [f64; 3],
    /// Velocity.
    pub vel: [f64; 3],
    /// Mass.
    pub mass: f64,
    /// Solute mass fraction.
    pub phi: f64,
    /// Smoothing length.
    pub h: f64,
    /// Lattice (group) index.
    pub group: u32,
}

impl Particles {
    /// An empty store whose first tag will be 0.
    pub fn new() -> Self {
        Self::default()
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.tag.len()
    }

    /// True if there are no particles.
    pub fn is_empty(&self) -> bool {
        self.tag.is_empty()
    }

    /// The tag the next added particle will get.
    pub fn next_tag(&self) -> Tag {
        self.next_tag
    }

    /// Add a particle with a fresh tag; returns the tag.
    pub fn push(&mut self, p: NewParticle) -> Tag {
        let tag = self.next_tag;
        self.next_tag += 1;
        self.tag.push(tag);
        self.kind.push(p.kind);
        self.pos.push(p.pos);
        self.vel.push(p.vel);
        self.mass.push(p.mass);
        self.phi.push(p.phi);
        self.h.push(p.h);
        self.rho.push(0.0);
        self.nu.push(0.0);
        self.group.push(p.group);
        tag
    }

    /// Remove the particle at storage index `i` (the last particle moves into its slot).
    pub fn swap_remove(&mut self, i: usize) {
        struct SwapRemove(usize);
        impl FieldOp for SwapRemove {
            fn apply<T: Copy>(&mut self, v: &mut Vec<T>) {
                v.swap_remove(self.0);
            }
        }
        self.each_field(&mut SwapRemove(i));
    }

    /// Apply `op` to every per-particle array: the one list of the store's fields, so that
    /// reordering, filtering and removing treat every field alike (a new field is added here and
    /// in [`Particles::push`]).
    pub fn each_field(&mut self, op: &mut impl FieldOp) {
        op.apply(&mut self.tag);
        op.apply(&mut self.kind);
        op.apply(&mut self.pos);
        op.apply(&mut self.vel);
        op.apply(&mut self.mass);
        op.apply(&mut self.phi);
        op.apply(&mut self.h);
        op.apply(&mut self.rho);
        op.apply(&mut self.nu);
        op.apply(&mut self.group);
    }

    /// Keep the particles with `keep[i]` (in their storage order), drop the others.
    pub fn retain_mask(&mut self, keep: &[bool]) {
        struct Retain<'a>(&'a [bool]);
        impl FieldOp for Retain<'_> {
            fn apply<T: Copy>(&mut self, v: &mut Vec<T>) {
                retain_mask(v, self.0);
            }
        }
        self.each_field(&mut Retain(keep));
    }

    /// Total mass of fluid particles.
    pub fn fluid_mass(&self) -> f64 {
        self.fluid_indices().map(|i| self.mass[i]).sum()
    }

    /// Reorder storage: new slot k holds the particle that was at `order[k]` (a permutation).
    pub fn permute(&mut self, order: &[usize]) {
        self.permute_with(order, &mut PermuteScratch::default());
    }

    /// [`Particles::permute`] with the bookkeeping array in `scratch` (no allocation once it has
    /// grown to the particle count): every field is permuted in place, cycle by cycle.
    pub fn permute_with(&mut self, order: &[usize], scratch: &mut PermuteScratch) {
        self.each_field(&mut Permute {
            order,
            done: &mut scratch.done,
        });
    }

    /// Total solute Σ m_i φ_i over fluid particles (walls are Dirichlet reservoirs).
    pub fn solute(&self) -> f64 {
        self.fluid_indices()
            .map(|i| self.mass[i] * self.phi[i])
            .sum()
    }

    /// Total momentum Σ m_i v_i over fluid particles.
    pub fn momentum(&self) -> [f64; 3] {
        let mut p = [0.0; 3];
        for i in self.fluid_indices() {
            for (k, pk) in p.iter_mut().enumerate() {
                *pk += self.mass[i] * self.vel[i][k];
            }
        }
        p
    }

    /// Storage indices of fluid particles.
    pub fn fluid_indices(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.len()).filter(|&i| self.kind[i] == Kind::Fluid)
    }

    /// Storage indices sorted by tag (for order-independent output and hashing).
    pub fn indices_by_tag(&self) -> Vec<usize> {
        let mut idx: Vec<usize> = (0..self.len()).collect();
        idx.sort_unstable_by_key(|&i| self.tag[i]);
        idx
    }
}

/// An operation applied alike to every per-particle array of a store
/// ([`Particles::each_field`]).
pub trait FieldOp {
    /// Apply the operation to one array.
    fn apply<T: Copy>(&mut self, v: &mut Vec<T>);
}

/// The bookkeeping of in-place permutations ([`Particles::permute_with`], and the integrator's
/// per-particle arrays), kept so that a reorder does not allocate.
#[derive(Debug, Clone, Default)]
pub struct PermuteScratch {
    done: Vec<bool>,
}

/// Reorders arrays in place: `v[k] ← v[order[k]]`.
pub struct Permute<'a> {
    /// The permutation.
    pub order: &'a [usize],
    /// Scratch: which slots hold their final value.
    pub done: &'a mut Vec<bool>,
}

impl FieldOp for Permute<'_> {
    fn apply<T: Copy>(&mut self, v: &mut Vec<T>) {
        permute_in_place(v, self.order, self.done);
    }
}

impl PermuteScratch {
    /// A [`Permute`] of `order` with this scratch.
    pub fn by<'a>(&'a mut self, order: &'a [usize]) -> Permute<'a> {
        Permute {
            order,
            done: &mut self.done,
        }
    }
}

/// `v[k] ← v[order[k]]` (a permutation of 0..v.len()) in place, following each cycle once; `done`
/// is scratch. Pure data movement: the values are the same bits as a gather into a new array.
pub fn permute_in_place<T: Copy>(v: &mut [T], order: &[usize], done: &mut Vec<bool>) {
    debug_assert_eq!(v.len(), order.len());
    done.clear();
    done.resize(v.len(), false);
    for start in 0..v.len() {
        if done[start] {
            continue;
        }
        let first = v[start];
        let mut k = start;
        loop {
            done[k] = true;
            let src = order[k];
            if src == start {
                v[k] = first;
                break;
            }
            v[k] = v[src];
            k = src;
        }
    }
}

/// Keep the elements with `keep[i]`, in order.
pub fn retain_mask<T>(v: &mut Vec<T>, keep: &[bool]) {
    let mut k = 0;
    v.retain(|_| {
        let r = keep[k];
        k += 1;
        r
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_in_place_permutation_equals_the_gather() {
        let n = 97;
        // A permutation with cycles of many lengths (and fixed points).
        let mut order: Vec<usize> = (0..n).collect();
        let mut k = 7u64;
        for i in (1..n).rev() {
            k = k
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            order.swap(i, (k >> 33) as usize % (i + 1));
        }
        let v: Vec<[f64; 3]> = (0..n).map(|i| [i as f64, -(i as f64), 0.5]).collect();
        let want: Vec<[f64; 3]> = order.iter().map(|&k| v[k]).collect();
        let mut got = v.clone();
        permute_in_place(&mut got, &order, &mut Vec::new());
        assert_eq!(got, want);
    }

    fn p(x: f64) -> NewParticle {
        NewParticle {
            kind: Kind::Fluid,
            pos: [x, 0.0, 0.0],
            vel: [0.0; 3],
            mass: 1.0,
            phi: 0.5,
            h: 1.0,
            group: 0,
        }
    }

    #[test]
    fn tags_are_unique_and_never_reused() {
        let mut ps = Particles::new();
        let a = ps.push(p(0.0));
        let b = ps.push(p(1.0));
        ps.swap_remove(0);
        let c = ps.push(p(2.0));
        assert_eq!((a, b, c), (0, 1, 2));
        assert_eq!(ps.tag, vec![1, 2]);
        assert_eq!(ps.pos[0][0], 1.0);
    }
}
