// Block allocation, shared by block_request.comp (requests from a depth image) and
// block_retry.comp (requests deferred by an earlier round). Include after block_map.glsl (with
// BLOCK_TABLE_WRITE). Lock-free and without waiting on other invocations (no forward-progress
// assumption between the lanes of a subgroup). request_block(b) probes the hash up to b's entry or
// the first empty or claimed one:
//   - a published entry (a slot) with key b: the block is marked requested this frame
//     (last_frame = 2 frame; block_list lists the marked blocks for integration);
//   - an empty entry: the request claims it with atomicCompSwap(EMPTY -> CLAIMED_ENTRY), writes b
//     to entry_keys[entry] and appends the claim (entry, b) to the claims list; block_publish gives
//     it a slot (marked requested) in the next dispatch;
//   - a claimed entry: when entry_keys[entry] is b, the block is being allocated and the request
//     is done; otherwise (another block, or b's claim not visible yet) b is deferred to the next
//     round's list.
// Within a dispatch entries only go EMPTY -> CLAIMED, so a published entry's key (written by an
// earlier dispatch) is always readable; an entry key read before its claimer wrote it only defers
// the request. (An entry released when the pool was full keeps a stale entry key; a request
// dropped on it is a block the pool refused, counted in STAT_POOL_FULL, and the host repeats the
// frame's allocation after growing the pool.) lavapipe runs every branch with masked lanes, taken
// or not, so the common path (found, marked) is kept to a tight probe and one store, the claim
// path to straight-line code; no memoryBarrierBuffer (in lavapipe 22.3 one in divergent code
// stopped the invocation after a few calls).
// Bindings (both kernels): 1 table, 2 keys, 3 last_frame (uint per slot), 4 stats (uint[16],
//   block_stats.glsl), 5 claims (uvec4[claims_cap]: entry, block xyz), 6 deferred_out
//   (ivec4[deferred_cap]), 7 entry_keys (ivec4 per table entry: the block claiming it).
// Reference: vkfusion.reference.sparse_tsdf.visible_blocks (the allocated set),
//   tests/shaders/test_block_alloc.py
#ifndef VKF_BLOCK_ALLOC_GLSL
#define VKF_BLOCK_ALLOC_GLSL

#include "block_stats.glsl"

layout(std430, binding = 3) buffer LastFrame { uint last_frame[]; };
layout(std430, binding = 4) buffer Stats { uint stats[]; };
layout(std430, binding = 5) writeonly buffer Claims { uvec4 claims[]; };
layout(std430, binding = 6) writeonly buffer DeferredOut { ivec4 deferred_out[]; };
layout(std430, binding = 7) coherent buffer EntryKeys { ivec4 entry_keys[]; };

struct AllocParams {
    uint frame;         // id of the frame being integrated (last_frame marks 2 frame and 2 frame + 1)
    uint table_mask;    // hash table entries - 1 (a power of two minus one)
    uint claims_cap;    // entries of the claims list
    uint deferred_cap;  // entries of the deferred list
    uint stat_out;      // STAT_DEFERRED_A or _B: the list deferred requests go to
};

// b's slot, or (EMPTY_ENTRY / CLAIMED_ENTRY) the value of the entry e where the probe stopped.
uint probe_block(ivec3 b, uint mask, out uint e) {
    e = block_hash(b) & mask;
    for (uint probe = 0u; probe <= mask; ++probe, e = (e + 1u) & mask) {
        uint s = block_table[e];
        if (s == EMPTY_ENTRY || s == CLAIMED_ENTRY || all(equal(block_keys[s].xyz, b))) return s;
    }
    return CLAIMED_ENTRY;  // a full table (never: the map keeps it at most half full): deferred
}

void defer(ivec3 b, AllocParams a) {
    uint n = atomicAdd(stats[a.stat_out], 1u);
    if (n < a.deferred_cap)
        deferred_out[n] = ivec4(b, 0);
    else
        atomicAdd(stats[STAT_DEFERRED_FULL], 1u);
}

// One request for block b (see the header).
void request_block(ivec3 b, AllocParams a) {
    uint e;
    uint s = probe_block(b, a.table_mask, e);
    if (s < CLAIMED_ENTRY) {
        if (last_frame[s] < 2u * a.frame) last_frame[s] = 2u * a.frame;
        return;
    }
    if (s == EMPTY_ENTRY) s = atomicCompSwap(block_table[e], EMPTY_ENTRY, CLAIMED_ENTRY);
    if (s == EMPTY_ENTRY) {
        entry_keys[e] = ivec4(b, 0);
        uint n = atomicAdd(stats[STAT_CLAIMS], 1u);
        if (n < a.claims_cap) {
            claims[n] = uvec4(e, uvec3(b));
        } else {
            atomicExchange(block_table[e], EMPTY_ENTRY);  // cannot be published: give the entry back
            atomicAdd(stats[STAT_CLAIMS_FULL], 1u);       // the host grows the pool (and the list) and repeats
        }
    } else if (s != CLAIMED_ENTRY || any(notEqual(entry_keys[e].xyz, b))) {
        defer(b, a);  // lost the race to another block, or its claim is not visible yet
    }
}

#endif
