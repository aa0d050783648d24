// The sparse voxel-block map (vkf::BlockMap): world voxel addressing, the block hash and the
// block neighbourhood, shared by the sparse kernels. Include after tsdf_voxel.glsl (the pool's
// voxels use its packing and its 4-slab load_voxel/store_voxel: pool index = slot * 512 + local;
// a page is a slab of 2^SLAB_SHIFT voxels).
//
// Geometry: the world origin is a voxel corner; world voxel v = (i, j, k) (any sign) has its centre
// at (v + 0.5) * voxel_m. Block b = floor(v / 8) (arithmetic shift) holds voxels 8 b .. 8 b + 7;
// local voxel l = v - 8 b at local index l.x + 8 (l.y + 8 l.z).
// Hash table (uint[mask + 1], open addressing, linear probing from block_hash(b) & mask): an entry
// is EMPTY_ENTRY, CLAIMED_ENTRY (being allocated in this dispatch, block_alloc.glsl; published by
// block_publish) or the pool slot holding the block, whose coordinates are keys[slot].xyz. Entries never go back to
// empty while the map lives (blocks are never freed), so a probe may stop at the first empty entry.
// Neighbours: neighbors[27 slot + n] is the slot of block b + offset(n) or NO_BLOCK, n =
// (dx + 1) + 3 (dy + 1) + 9 (dz + 1) (n = 13 is the block itself).
//
// Define BLOCK_KEYS_BINDING (and BLOCK_TABLE_BINDING, BLOCK_NEIGHBORS_BINDING where needed)
// before including; BLOCK_TABLE_WRITE gives a writable table (claims), BLOCK_KEYS_WRITE writable keys.
#ifndef VKF_BLOCK_MAP_GLSL
#define VKF_BLOCK_MAP_GLSL

const uint BLOCK_VOXELS = 512u;
const uint EMPTY_ENTRY = 0xffffffffu;
const uint CLAIMED_ENTRY = 0xfffffffeu;
const uint NO_BLOCK = 0xffffffffu;
const uint SELF_NEIGHBOR = 13u;

#ifdef BLOCK_TABLE_BINDING
#ifdef BLOCK_TABLE_WRITE
layout(std430, binding = BLOCK_TABLE_BINDING) coherent buffer BlockTable { uint block_table[]; };
#else
layout(std430, binding = BLOCK_TABLE_BINDING) readonly buffer BlockTable { uint block_table[]; };
#endif
#endif
#ifdef BLOCK_KEYS_WRITE
layout(std430, binding = BLOCK_KEYS_BINDING) buffer BlockKeys { ivec4 block_keys[]; };
#else
layout(std430, binding = BLOCK_KEYS_BINDING) readonly buffer BlockKeys { ivec4 block_keys[]; };
#endif

// 32-bit hash of block coordinates (three odd multipliers, then the murmur3 finaliser).
uint block_hash(ivec3 b) {
    uint h = uint(b.x) * 0x8da6b343u ^ uint(b.y) * 0xd8163841u ^ uint(b.z) * 0xcb1ab31fu;
    h ^= h >> 16;
    h *= 0x85ebca6bu;
    h ^= h >> 13;
    h *= 0xc2b2ae35u;
    return h ^ (h >> 16);
}

ivec3 block_of_voxel(ivec3 v) { return v >> ivec3(BRICK_SHIFT); }

uint local_index(ivec3 v) {
    ivec3 l = v & ivec3(BRICK_SIZE - 1u);
    return uint(l.x) + BRICK_SIZE * (uint(l.y) + BRICK_SIZE * uint(l.z));
}

#ifdef BLOCK_TABLE_BINDING
// Slot of block b, or NO_BLOCK. Claimed entries count as other blocks (none exist outside the
// allocation kernels).
uint find_block(ivec3 b, uint mask) {
    uint e = block_hash(b) & mask;
    for (uint probe = 0u; probe <= mask; ++probe, e = (e + 1u) & mask) {
        uint s = block_table[e];
        if (s == EMPTY_ENTRY) return NO_BLOCK;
        if (s != CLAIMED_ENTRY && all(equal(block_keys[s].xyz, b))) return s;
    }
    return NO_BLOCK;
}
#endif

uint neighbor_index(ivec3 d) { return uint(d.x + 1 + 3 * (d.y + 1) + 9 * (d.z + 1)); }
ivec3 neighbor_offset(uint n) { return ivec3(int(n % 3u), int((n / 3u) % 3u), int(n / 9u)) - 1; }

#ifdef BLOCK_NEIGHBORS_BINDING
#ifdef BLOCK_NEIGHBORS_WRITE
layout(std430, binding = BLOCK_NEIGHBORS_BINDING) buffer BlockNeighbors { uint block_neighbors[]; };
#else
layout(std430, binding = BLOCK_NEIGHBORS_BINDING) readonly buffer BlockNeighbors { uint block_neighbors[]; };
#endif

// A block and its slot, the anchor of neighbourhood lookups along a ray.
struct BlockRef {
    ivec3 block;
    uint slot;  // NO_BLOCK where unallocated
};

// Slot of block `anchor.block + d` for d in [-1, 1]^3 (anchor allocated), through the neighbours.
uint neighbor_slot(BlockRef anchor, ivec3 d) {
    if (all(equal(d, ivec3(0)))) return anchor.slot;
    return block_neighbors[27u * anchor.slot + neighbor_index(d)];
}

#ifdef TSDF_BINDING
// The packed voxel v of the block beside `anchor` (|block(v) - anchor.block| <= 1 per axis);
// EMPTY_VOXEL (weight 0) in unallocated blocks.
uint load_world_voxel(BlockRef anchor, ivec3 v) {
    uint s = neighbor_slot(anchor, block_of_voxel(v) - anchor.block);
    return s == NO_BLOCK ? EMPTY_VOXEL : load_voxel(s * BLOCK_VOXELS + local_index(v));
}
#endif
#endif

#endif
