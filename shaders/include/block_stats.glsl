// The counters of one sparse integration (the stats buffer, uint[STAT_COUNT]); the host reads
// them after each integration (vkf::BlockMap::IntegrationStats).
#ifndef VKF_BLOCK_STATS_GLSL
#define VKF_BLOCK_STATS_GLSL

const uint STAT_USED = 0u;           // slots handed out so far (allocated blocks)
const uint STAT_VISIBLE = 1u;        // blocks listed for integration in this submission
const uint STAT_CLAIMS = 2u;         // claims of the current round
const uint STAT_DEFERRED_A = 3u;     // requests in deferred list A (rounds alternate A and B)
const uint STAT_DEFERRED_B = 4u;
const uint STAT_NEW = 5u;            // blocks allocated in this submission
const uint STAT_POOL_FULL = 6u;      // claims refused because the pool was full
const uint STAT_CLAIMS_FULL = 7u;    // claims dropped because the claims list (as long as the pool) was full
const uint STAT_DEFERRED_FULL = 8u;  // requests dropped because a deferred list was full
const uint STAT_SLOW_TILES = 9u;     // pixel blocks block_request hands to its claiming variant
const uint STAT_VIEW_LISTED = 10u;   // of STAT_VISIBLE: blocks listed because the frame's free space reaches them
const uint STAT_COUNT = 16u;

#endif
