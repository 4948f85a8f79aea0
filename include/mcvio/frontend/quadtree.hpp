#pragma once
// The paper's quad-tree filter (after ORB-SLAM's keypoint distribution): the image is split
// into quadrants, recursively, until there are at least as many non-empty nodes as features
// wanted (or no node with two or more corners is left to split); each node then keeps its
// highest-scoring corner. The result is spread over the image instead of clustered where the
// texture is richest.
#include <cstddef>
#include <vector>

#include "mcvio/frontend/harris.hpp"

namespace mcvio::fe {

/// Indices into `corners` of at most `wanted` selected corners (best score first).
std::vector<std::size_t> quadTreeSelect(const std::vector<Corner>& corners, std::size_t wanted, int width, int height);

}  // namespace mcvio::fe
