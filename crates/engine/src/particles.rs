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
        self.tag.swap_remove(i);
        self.kind.swap_remove(i);
        self.pos.swap_remove(i);
        self.vel.swap_remove(i);
        self.mass.swap_remove(i);
        self.phi.swap_remove(i);
        self.h.swap_remove(i);
        self.rho.swap_remove(i);
        self.nu.swap_remove(i);
        self.group.swap_remove(i);
    }

    /// Keep the particles with `keep[i]` (in their storage order), drop the others.
    pub fn retain_mask(&mut self, keep: &[bool]) {
        fn apply<T>(v: &mut Vec<T>, keep: &[bool]) {
            let mut k = 0;
            v.retain(|_| {
                let r = keep[k];
                k += 1;
                r
            });
        }
        apply(&mut self.tag, keep);
        apply(&mut self.kind, keep);
        apply(&mut self.pos, keep);
        apply(&mut self.vel, keep);
        apply(&mut self.mass, keep);
        apply(&mut self.phi, keep);
        apply(&mut self.h, keep);
        apply(&mut self.rho, keep);
        apply(&mut self.nu, keep);
        apply(&mut self.group, keep);
    }

    /// Total mass of fluid particles.
    pub fn fluid_mass(&self) -> f64 {
        self.fluid_indices().map(|i| self.mass[i]).sum()
    }

    /// Reorder storage: new slot k holds the particle that was at `order[k]` (a permutation).
    pub fn permute(&mut self, order: &[usize]) {
        self.permute_with(order, &mut PermuteScratch::default());
    }

    /// [`Particles::permute`] through the spare arrays of `scratch` (no allocation once they have
    /// grown to the particle count).
    pub fn permute_with(&mut self, order: &[usize], scratch: &mut PermuteScratch) {
        let s = scratch;
        permute_vec(&mut self.tag, order, &mut s.u64s);
        permute_vec(&mut self.kind, order, &mut s.kinds);
        permute_vec(&mut self.pos, order, &mut s.v3s);
        permute_vec(&mut self.vel, order, &mut s.v3s);
        permute_vec(&mut self.mass, order, &mut s.f64s);
        permute_vec(&mut self.phi, order, &mut s.f64s);
        permute_vec(&mut self.h, order, &mut s.f64s);
        permute_vec(&mut self.rho, order, &mut s.f64s);
        permute_vec(&mut self.nu, order, &mut s.f64s);
        permute_vec(&mut self.group, order, &mut s.u32s);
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

/// Spare arrays, one per element type, through which [`Particles::permute_with`] (and the
/// integrator's per-particle arrays) reorder without allocating: each field is gathered into the
/// spare of its type, and the two are swapped.
#[derive(Debug, Clone, Default)]
pub struct PermuteScratch {
    f64s: Vec<f64>,
    v3s: Vec<[f64; 3]>,
    u64s: Vec<u64>,
    u32s: Vec<u32>,
    kinds: Vec<Kind>,
}

impl PermuteScratch {
    /// Reorder an `f64` array (see [`permute_vec`]).
    pub fn f64s(&mut self, v: &mut Vec<f64>, order: &[usize]) {
        permute_vec(v, order, &mut self.f64s);
    }

    /// Reorder a `[f64; 3]` array (see [`permute_vec`]).
    pub fn v3s(&mut self, v: &mut Vec<[f64; 3]>, order: &[usize]) {
        permute_vec(v, order, &mut self.v3s);
    }
}

/// `v[k] ← v[order[k]]` through `spare` (which ends up holding the old array, for the next call).
pub fn permute_vec<T: Copy>(v: &mut Vec<T>, order: &[usize], spare: &mut Vec<T>) {
    spare.clear();
    spare.extend(order.iter().map(|&k| v[k]));
    std::mem::swap(v, spare);
}

#[cfg(test)]
mod tests {
    use super::*;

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
