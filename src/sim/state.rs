//! Bit-level fingerprints of the simulated state, for determinism checks: the same seed and build must give the
//! same hash.

use rapier3d::prelude::*;

/// The state hash's algorithm, recorded with every stored hash (the determinism guard's build id).
pub const HASH_ALGORITHM: &str = "fnv1a-64";

use crate::hash::Fnv1a;

/// Hashes, in order: for every rigid body in handle order, its handle (index, generation as u32), the bit
/// patterns (IEEE-754, little-endian) of its translation x, y, z, rotation x, y, z, w, linear and angular
/// velocity x, y, z; then every multibody's links in order, each joint coordinate's bits. FNV-1a 64.
pub fn hash_world(world: &PhysicsWorld) -> u64 {
    let mut h = Fnv1a::new();
    for (handle, rb) in world.bodies.iter() {
        let (index, generation) = handle.into_raw_parts();
        h.u32(index);
        h.u32(generation);
        let p = rb.position();
        let lv = rb.linvel();
        let av = rb.angvel();
        for v in [
            p.translation.x,
            p.translation.y,
            p.translation.z,
            p.rotation.x,
            p.rotation.y,
            p.rotation.z,
            p.rotation.w,
            lv.x,
            lv.y,
            lv.z,
            av.x,
            av.y,
            av.z,
        ] {
            h.u32(v.to_bits());
        }
    }
    for mb in world.multibody_joints.multibodies() {
        for link in mb.links() {
            for c in link.joint().coords() {
                h.u32(c.to_bits());
            }
        }
    }
    h.finish()
}
