//! Structure-of-arrays particle storage.
//!
//! One `Vec` per field, indexed by storage index. Storage order is an implementation detail (it may
//! be re-sorted for locality, and particles appear and vanish in split/merge); a particle's identity
//! is its `tag`, unique and never reused. Everything that must not depend on storage order — noise,
//! hashes, split/merge choices — goes through tags.

/// Unique, never-reused particle identity.
pub type Tag = u64;

/// Calls `$m!(tag, kind, …)` with the store's fields: the one list of them. A new per-particle
/// field is added here (and to the struct and [`Particles::push`]); every whole-store operation
/// (permute, retain, remove, pack, unpack) then carries it.
macro_rules! store_fields {
    ($m:ident) => {
        $m!(
            tag, kind, pos, vel, mass, phi, h, rho, nu, group, acc, rate, vel_pred, phi_pred
        )
    };
}

/// What a particle is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Kind {
    /// Fluid particle: integrated.
    #[default]
    Fluid,
    /// Frozen wall particle: in density sums, never integrated.
    Wall,
}

/// The particle store.
#[derive(Debug, Clone, Default, PartialEq)]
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
    /// Accelerations a_i of the last force evaluation: the velocity-Verlet memory of a moving
    /// run (MODEL §7; zero for fixed particles and walls).
    pub acc: Vec<[f64; 3]>,
    /// Solute rates R_i = dφ_i/dt of the last evaluation (`solute_integrator = "groot_warren"`;
    /// zero otherwise).
    pub rate: Vec<f64>,
    /// Predicted velocities ṽ_i = v_i + λΔt a_i of the drift, which the pair forces of the step
    /// read (MODEL §7; a crossed particle's is reflected with its v). Transient: made afresh by
    /// every drift, so not kept in a checkpoint ([`TRANSIENT`]); a store field so that migrants
    /// and ghosts carry them.
    pub vel_pred: Vec<[f64; 3]>,
    /// Predicted mass fractions φ̃_i = φ_i + λΔt R_i of the drift (`groot_warren` solute; the
    /// φ otherwise). Transient like [`Particles::vel_pred`].
    pub phi_pred: Vec<f64>,
    next_tag: Tag,
}

/// The store fields a drift makes afresh: a checkpoint does not keep them (they are not read
/// between two steps).
pub const TRANSIENT: &[&str] = &["vel_pred", "phi_pred"];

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
        self.acc.push([0.0; 3]);
        self.rate.push(0.0);
        self.vel_pred.push(p.vel);
        self.phi_pred.push(p.phi);
        tag
    }

    /// The store fields a checkpoint keeps: [`FIELDS`] without the [`TRANSIENT`] ones.
    pub fn persistent_fields() -> Vec<&'static str> {
        FIELDS
            .iter()
            .copied()
            .filter(|f| !TRANSIENT.contains(f))
            .collect()
    }

    /// Remove the particle at storage index `i` (the last particle moves into its slot).
    pub fn swap_remove(&mut self, i: usize) {
        struct SwapRemove(usize);
        impl FieldOp for SwapRemove {
            fn apply<T: Field>(&mut self, _: &'static str, v: &mut Vec<T>) {
                v.swap_remove(self.0);
            }
        }
        self.each_field(&mut SwapRemove(i));
    }

    /// Apply `op` to every per-particle array, in the order of [`FIELDS`], so that reordering,
    /// filtering, removing and packing treat every field alike.
    pub fn each_field(&mut self, op: &mut impl FieldOp) {
        macro_rules! apply {
            ($($f:ident),*) => { $( op.apply(stringify!($f), &mut self.$f); )* };
        }
        store_fields!(apply);
    }

    /// Show `op` every per-particle array, read only, in the order of [`FIELDS`].
    pub fn visit_fields(&self, op: &mut impl FieldVisit) {
        macro_rules! visit {
            ($($f:ident),*) => { $( op.visit(stringify!($f), &self.$f); )* };
        }
        store_fields!(visit);
    }

    /// Append the particles at storage indices `indices` to `buf` as one contiguous record:
    /// field by field in the order of [`FIELDS`], each value in its little-endian bytes
    /// ([`Field`]), [`Particles::packed_size`] bytes per particle. The form in which particles
    /// travel (a checkpoint; later a migration or a ghost exchange between ranks); values come
    /// back bit for bit from [`Particles::unpack`].
    pub fn pack(&self, indices: &[usize], buf: &mut Vec<u8>) {
        self.pack_fields(FIELDS, indices, buf);
    }

    /// [`Particles::pack`] of the fields named in `fields` only (in the order of [`FIELDS`]):
    /// what a halo exchange sends when only those values have changed since the ghosts were made.
    pub fn pack_fields(&self, fields: &[&str], indices: &[usize], buf: &mut Vec<u8>) {
        struct Pack<'a> {
            fields: &'a [&'a str],
            indices: &'a [usize],
            buf: &'a mut Vec<u8>,
        }
        impl FieldVisit for Pack<'_> {
            fn visit<T: Field>(&mut self, name: &'static str, v: &[T]) {
                if !self.fields.contains(&name) {
                    return;
                }
                self.buf.reserve(self.indices.len() * T::BYTES);
                for &i in self.indices {
                    v[i].put(self.buf);
                }
            }
        }
        self.visit_fields(&mut Pack {
            fields,
            indices,
            buf,
        });
    }

    /// Bytes per particle of [`Particles::pack_fields`] with `fields`.
    pub fn packed_size_of(fields: &[&str]) -> usize {
        struct Size<'a>(&'a [&'a str], usize);
        impl FieldOp for Size<'_> {
            fn apply<T: Field>(&mut self, name: &'static str, _: &mut Vec<T>) {
                if self.0.contains(&name) {
                    self.1 += T::BYTES;
                }
            }
        }
        let mut size = Size(fields, 0);
        Particles::default().each_field(&mut size);
        size.1
    }

    /// Overwrite the fields named in `fields` of the particles `start..start + count` with the
    /// values `buf` holds, as [`Particles::pack_fields`] packed them (the other fields, and the
    /// other particles, unchanged).
    pub fn unpack_fields_into(
        &mut self,
        fields: &[&str],
        buf: &[u8],
        start: usize,
        count: usize,
    ) -> Result<(), PackError> {
        let want = count.saturating_mul(Self::packed_size_of(fields));
        if buf.len() != want || start + count > self.len() {
            return Err(PackError::Length {
                count,
                want,
                got: buf.len(),
            });
        }
        struct Into<'a> {
            fields: &'a [&'a str],
            buf: &'a [u8],
            slots: std::ops::Range<usize>,
            bad: Option<&'static str>,
        }
        impl FieldOp for Into<'_> {
            fn apply<T: Field>(&mut self, name: &'static str, v: &mut Vec<T>) {
                if !self.fields.contains(&name) {
                    return;
                }
                let (column, rest) = self.buf.split_at(self.slots.len() * T::BYTES);
                self.buf = rest;
                for (x, b) in v[self.slots.clone()]
                    .iter_mut()
                    .zip(column.chunks_exact(T::BYTES))
                {
                    match T::get(b) {
                        Some(y) => *x = y,
                        None => {
                            self.bad.get_or_insert(name);
                        }
                    }
                }
            }
        }
        let mut op = Into {
            fields,
            buf,
            slots: start..start + count,
            bad: None,
        };
        self.each_field(&mut op);
        match op.bad {
            Some(field) => Err(PackError::Value(field)),
            None => Ok(()),
        }
    }

    /// Bytes per particle of [`Particles::pack`].
    pub fn packed_size() -> usize {
        struct Size(usize);
        impl FieldOp for Size {
            fn apply<T: Field>(&mut self, _: &'static str, _: &mut Vec<T>) {
                self.0 += T::BYTES;
            }
        }
        let mut size = Size(0);
        Particles::default().each_field(&mut size);
        size.0
    }

    /// Append `count` particles packed by [`Particles::pack`] (their tags included; the next
    /// fresh tag moves past them). The whole of `buf` must be those particles.
    pub fn unpack(&mut self, buf: &[u8], count: usize) -> Result<(), PackError> {
        self.unpack_fields(FIELDS, buf, count)
    }

    /// [`Particles::unpack`] of records packed by [`Particles::pack_fields`] with `fields`: the
    /// other fields of the appended particles take their default (zero) values.
    pub fn unpack_fields(
        &mut self,
        fields: &[&str],
        buf: &[u8],
        count: usize,
    ) -> Result<(), PackError> {
        let want = count.saturating_mul(Self::packed_size_of(fields));
        if buf.len() != want {
            return Err(PackError::Length {
                count,
                want,
                got: buf.len(),
            });
        }
        struct Unpack<'a> {
            fields: &'a [&'a str],
            buf: &'a [u8],
            count: usize,
            bad: Option<&'static str>,
        }
        impl FieldOp for Unpack<'_> {
            fn apply<T: Field>(&mut self, name: &'static str, v: &mut Vec<T>) {
                if !self.fields.contains(&name) {
                    v.resize(v.len() + self.count, T::default());
                    return;
                }
                let (column, rest) = self.buf.split_at(self.count * T::BYTES);
                self.buf = rest;
                v.reserve(self.count);
                for b in column.chunks_exact(T::BYTES) {
                    match T::get(b) {
                        Some(x) => v.push(x),
                        None => {
                            self.bad.get_or_insert(name);
                            v.push(T::default());
                        }
                    }
                }
            }
        }
        let n0 = self.len();
        let mut op = Unpack {
            fields,
            buf,
            count,
            bad: None,
        };
        self.each_field(&mut op);
        if let Some(field) = op.bad {
            self.retain_mask(&(0..self.len()).map(|i| i < n0).collect::<Vec<_>>());
            return Err(PackError::Value(field));
        }
        if let Some(&max) = self.tag[n0..].iter().max() {
            self.next_tag = self.next_tag.max(max + 1);
        }
        Ok(())
    }

    /// Add a particle with a tag of at least `from` (exactly `from` when no held tag is `from` or
    /// more: the lattice sites of a decomposed start, pushed in increasing tag order with gaps);
    /// its tag. O(1), where [`Particles::set_next_tag`] scans the held tags.
    pub fn push_from_tag(&mut self, from: Tag, p: NewParticle) -> Tag {
        // Every held tag is below `next_tag` (push and set_next_tag keep it so): unique.
        self.next_tag = self.next_tag.max(from);
        self.push(p)
    }

    /// Set the tag the next added particle gets (a restored store continues the numbering of the
    /// run that saved it; never below one past the largest tag held).
    pub fn set_next_tag(&mut self, next: Tag) {
        let held = self.tag.iter().max().map_or(0, |&t| t + 1);
        self.next_tag = next.max(held);
    }

    /// Keep the first `n` particles, drop the rest (a rank's ghosts, after its owned particles).
    pub fn truncate(&mut self, n: usize) {
        struct Truncate(usize);
        impl FieldOp for Truncate {
            fn apply<T: Field>(&mut self, _: &'static str, v: &mut Vec<T>) {
                v.truncate(self.0);
            }
        }
        self.each_field(&mut Truncate(n));
    }

    /// Keep the particles with `keep[i]` (in their storage order), drop the others.
    pub fn retain_mask(&mut self, keep: &[bool]) {
        struct Retain<'a>(&'a [bool]);
        impl FieldOp for Retain<'_> {
            fn apply<T: Field>(&mut self, _: &'static str, v: &mut Vec<T>) {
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
        let n = self.len();
        let (lo, hi) = self
            .tag
            .iter()
            .fold((Tag::MAX, 0), |(lo, hi), &t| (lo.min(t), hi.max(t)));
        // Tags are unique and, but for the particles split and merged away, dense: a table
        // indexed by tag orders them in O(n) (a run's state, read every sample, has 10⁶ of
        // them); a sparse or repeated set falls back to the sort.
        if n > 0 && hi - lo < 2 * n as u64 {
            let mut slot = vec![usize::MAX; (hi - lo + 1) as usize];
            for (i, &t) in self.tag.iter().enumerate() {
                slot[(t - lo) as usize] = i;
            }
            let idx: Vec<usize> = slot.into_iter().filter(|&i| i != usize::MAX).collect();
            if idx.len() == n {
                return idx;
            }
        }
        let mut idx: Vec<usize> = (0..n).collect();
        idx.sort_unstable_by_key(|&i| self.tag[i]);
        idx
    }
}

/// The store's field names, in the order [`Particles::each_field`] and [`Particles::pack`] use.
pub const FIELDS: &[&str] = {
    macro_rules! names {
        ($($f:ident),*) => { &[$(stringify!($f)),*] };
    }
    store_fields!(names)
};

/// The element type of a per-particle array: plain data with a fixed little-endian byte form
/// (for [`Particles::pack`]).
pub trait Field: Copy + Default + 'static {
    /// Bytes of one value.
    const BYTES: usize;
    /// Append the value's bytes.
    fn put(&self, out: &mut Vec<u8>);
    /// The value of exactly [`Field::BYTES`] bytes (`None`: not a valid value).
    fn get(b: &[u8]) -> Option<Self>;
}

impl Field for f64 {
    const BYTES: usize = 8;
    fn put(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
    fn get(b: &[u8]) -> Option<Self> {
        Some(f64::from_le_bytes(b.try_into().ok()?))
    }
}

impl Field for u64 {
    const BYTES: usize = 8;
    fn put(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
    fn get(b: &[u8]) -> Option<Self> {
        Some(u64::from_le_bytes(b.try_into().ok()?))
    }
}

impl Field for u32 {
    const BYTES: usize = 4;
    fn put(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
    fn get(b: &[u8]) -> Option<Self> {
        Some(u32::from_le_bytes(b.try_into().ok()?))
    }
}

impl Field for [f64; 3] {
    const BYTES: usize = 24;
    fn put(&self, out: &mut Vec<u8>) {
        for x in self {
            x.put(out);
        }
    }
    fn get(b: &[u8]) -> Option<Self> {
        (b.len() == 24)
            .then(|| std::array::from_fn(|k| f64::get(&b[8 * k..8 * k + 8]).unwrap_or(0.0)))
    }
}

impl Field for Kind {
    const BYTES: usize = 1;
    fn put(&self, out: &mut Vec<u8>) {
        out.push(match self {
            Kind::Fluid => 0,
            Kind::Wall => 1,
        });
    }
    fn get(b: &[u8]) -> Option<Self> {
        match b {
            [0] => Some(Kind::Fluid),
            [1] => Some(Kind::Wall),
            _ => None,
        }
    }
}

/// Why packed particles could not be unpacked.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PackError {
    /// The buffer does not hold exactly the particles it should.
    #[error("{count} packed particles take {want} bytes, the buffer has {got}")]
    Length {
        /// Particles expected.
        count: usize,
        /// Bytes they take.
        want: usize,
        /// Bytes given.
        got: usize,
    },
    /// A value that no particle can have (a kind other than fluid or wall).
    #[error("an invalid value of the particle field `{0}`")]
    Value(&'static str),
}

/// An operation applied alike to every per-particle array of a store
/// ([`Particles::each_field`]).
pub trait FieldOp {
    /// Apply the operation to the array of the field `name`.
    fn apply<T: Field>(&mut self, name: &'static str, v: &mut Vec<T>);
}

/// A read-only look at every per-particle array of a store ([`Particles::visit_fields`]).
pub trait FieldVisit {
    /// Look at the array of the field `name`.
    fn visit<T: Field>(&mut self, name: &'static str, v: &[T]);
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
    fn apply<T: Field>(&mut self, _: &'static str, v: &mut Vec<T>) {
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

    /// The table path (dense tags, with gaps) and the sort (sparse or repeated tags) give the
    /// order of a plain sort by tag.
    #[test]
    fn indices_by_tag_is_the_sort_by_tag_for_dense_sparse_and_repeated_tags() {
        let sorted = |ps: &Particles| {
            let mut idx: Vec<usize> = (0..ps.len()).collect();
            idx.sort_by_key(|&i| ps.tag[i]);
            idx
        };
        for tags in [
            vec![5u64, 3, 9, 4, 8, 6, 7], // dense, shuffled
            vec![40, 3, 17, 9],           // gaps within 2n
            vec![1_000_000, 3, 77, 5],    // sparse
            vec![2, 2, 1],                // repeated (never in a run)
        ] {
            let mut ps = Particles::new();
            for (j, &t) in tags.iter().enumerate() {
                ps.push(p(j as f64));
                ps.tag[j] = t;
            }
            let got = ps.indices_by_tag();
            let want = sorted(&ps);
            let key = |v: &[usize]| v.iter().map(|&i| ps.tag[i]).collect::<Vec<_>>();
            assert_eq!(key(&got), key(&want), "{tags:?}");
            let mut seen = got.clone();
            seen.sort_unstable();
            assert_eq!(
                seen,
                (0..ps.len()).collect::<Vec<_>>(),
                "a permutation: {tags:?}"
            );
        }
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
    fn packed_particles_come_back_bit_for_bit_with_every_field() {
        let mut ps = Particles::new();
        for k in 0..5 {
            let mut q = p(k as f64 * 0.37);
            q.kind = if k % 2 == 0 { Kind::Fluid } else { Kind::Wall };
            q.vel = [-0.0, 1e-300, f64::MIN_POSITIVE];
            q.group = k;
            ps.push(q);
        }
        ps.rho
            .iter_mut()
            .enumerate()
            .for_each(|(i, r)| *r = 0.1 * i as f64);
        ps.nu[3] = f64::NAN;
        let mut buf = Vec::new();
        ps.pack(&[4, 1, 3], &mut buf);
        assert_eq!(buf.len(), 3 * Particles::packed_size());
        let mut back = Particles::new();
        back.unpack(&buf, 3).unwrap();
        assert_eq!(back.tag, vec![4, 1, 3]);
        for (k, &i) in [4usize, 1, 3].iter().enumerate() {
            let same = |a: f64, b: f64| a.to_bits() == b.to_bits();
            assert!(same(back.nu[k], ps.nu[i]) && same(back.rho[k], ps.rho[i]));
            assert_eq!(back.pos[k].map(f64::to_bits), ps.pos[i].map(f64::to_bits));
            assert_eq!(back.vel[k].map(f64::to_bits), ps.vel[i].map(f64::to_bits));
            assert_eq!((back.kind[k], back.group[k]), (ps.kind[i], ps.group[i]));
        }
        // The next fresh tag is past the unpacked ones; a corrupt kind is refused and leaves the
        // store as it was.
        assert_eq!(back.push(p(0.0)), 5);
        let kind_at = 3 * 8; // after the three tags
        buf[kind_at] = 7;
        let n = back.len();
        assert_eq!(back.unpack(&buf, 3), Err(PackError::Value("kind")));
        assert_eq!(back.len(), n);
        assert!(matches!(
            back.unpack(&buf[1..], 3),
            Err(PackError::Length { .. })
        ));
        assert_eq!(FIELDS.len(), 14);
        // A checkpoint's records leave out the drift's predictions: they come back as zeros.
        let fields = Particles::persistent_fields();
        assert_eq!(fields.len(), 12);
        let mut buf = Vec::new();
        ps.pack_fields(&fields, &[4, 1], &mut buf);
        let mut back = Particles::new();
        back.unpack_fields(&fields, &buf, 2).unwrap();
        assert_eq!(back.vel[1].map(f64::to_bits), ps.vel[1].map(f64::to_bits));
        assert_eq!((back.vel_pred[1], back.phi_pred[1]), ([0.0; 3], 0.0));
        assert_eq!(back.len(), 2);
    }

    /// Some fields of some particles, packed and written over other slots: those fields of those
    /// slots change, bit for bit, and nothing else does.
    #[test]
    fn packed_fields_overwrite_only_their_fields_of_their_slots() {
        let mut ps = Particles::new();
        for k in 0..6 {
            ps.push(p(k as f64 * 0.5));
        }
        ps.rho
            .iter_mut()
            .enumerate()
            .for_each(|(i, r)| *r = 1.0 + i as f64);
        let before = ps.clone();
        let fields = ["pos", "rho"];
        assert_eq!(Particles::packed_size_of(&fields), 24 + 8);
        let mut buf = Vec::new();
        ps.pack_fields(&fields, &[0, 1], &mut buf);
        assert_eq!(buf.len(), 2 * 32);
        ps.unpack_fields_into(&fields, &buf, 4, 2).unwrap();
        for (dst, src) in [(4, 0), (5, 1)] {
            assert_eq!(ps.pos[dst], before.pos[src]);
            assert_eq!(ps.rho[dst], before.rho[src]);
            assert_eq!(ps.vel[dst], before.vel[dst]);
            assert_eq!(ps.tag[dst], before.tag[dst]);
        }
        assert_eq!(ps.pos[..4], before.pos[..4]);
        assert!(matches!(
            ps.unpack_fields_into(&fields, &buf, 5, 2),
            Err(PackError::Length { .. })
        ));
        assert!(matches!(
            ps.unpack_fields_into(&fields, &buf[1..], 4, 2),
            Err(PackError::Length { .. })
        ));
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
