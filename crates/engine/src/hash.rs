//! A platform-independent hash of the state, for bit-identity checks.

use crate::particles::Particles;
use std::hash::Hasher;

/// FNV-1a (64-bit) over tag, position, velocity and φ bit patterns, in tag order.
///
/// Independent of storage order and of the platform; equal hashes mean (up to hash collisions)
/// bit-identical trajectories.
pub fn trajectory_hash(particles: &Particles) -> u64 {
    let mut h = fnv::FnvHasher::default();
    for i in particles.indices_by_tag() {
        h.write_u64(particles.tag[i]);
        for k in 0..3 {
            h.write_u64(particles.pos[i][k].to_bits());
        }
        for k in 0..3 {
            h.write_u64(particles.vel[i][k].to_bits());
        }
        h.write_u64(particles.phi[i].to_bits());
    }
    h.finish()
}
