#include "mcvio/frontend/quadtree.hpp"

#include <algorithm>
#include <cstdint>

namespace mcvio::fe {

namespace {
// A node: its rectangle and its corners, the range [begin, end) of the shared index array.
struct Node {
  float x0, y0, x1, y1;
  std::uint32_t begin, end;
};
}  // namespace

std::vector<std::size_t> quadTreeSelect(const std::vector<Corner>& corners, std::size_t wanted, int width, int height) {
  std::vector<std::size_t> out;
  if (wanted == 0 || corners.empty()) return out;
  // Scratch kept per thread: the tracker calls this every frame, and allocating each node's
  // list anew was most of its time (13 us a frame for ~55 candidates).
  thread_local std::vector<Node> nodes, next;
  thread_local std::vector<std::uint32_t> items, moved;
  thread_local std::vector<std::uint8_t> quadrant;
  const auto n = static_cast<std::uint32_t>(corners.size());
  items.resize(n);
  moved.resize(n);
  quadrant.resize(n);
  for (std::uint32_t i = 0; i < n; ++i) items[i] = i;
  nodes.assign(1, Node{0.f, 0.f, static_cast<float>(width), static_cast<float>(height), 0, n});

  // Split in rounds: each round splits every node holding two or more corners into its four
  // quadrants and drops empty children, until enough nodes exist or nothing can split. A
  // split sorts the node's range into its quadrants stably (corners keep their order).
  while (nodes.size() < wanted) {
    next.clear();
    bool split_any = false;
    for (const Node& nd : nodes) {
      const bool tiny = nd.x1 - nd.x0 < 1.0f || nd.y1 - nd.y0 < 1.0f;
      if (nd.end - nd.begin < 2 || tiny) {
        next.push_back(nd);
        continue;
      }
      split_any = true;
      const float mx = 0.5f * (nd.x0 + nd.x1), my = 0.5f * (nd.y0 + nd.y1);
      std::uint32_t count[4] = {};
      for (std::uint32_t k = nd.begin; k < nd.end; ++k) {
        const Corner& c = corners[items[k]];
        quadrant[k] = static_cast<std::uint8_t>((c.x >= mx ? 1 : 0) + (c.y >= my ? 2 : 0));
        ++count[quadrant[k]];
      }
      std::uint32_t start[4], at[4];
      start[0] = at[0] = nd.begin;
      for (int q = 1; q < 4; ++q) start[q] = at[q] = start[q - 1] + count[q - 1];
      for (std::uint32_t k = nd.begin; k < nd.end; ++k) moved[at[quadrant[k]]++] = items[k];
      std::copy(moved.begin() + nd.begin, moved.begin() + nd.end, items.begin() + nd.begin);
      const float bounds[4][4] = {
          {nd.x0, nd.y0, mx, my}, {mx, nd.y0, nd.x1, my}, {nd.x0, my, mx, nd.y1}, {mx, my, nd.x1, nd.y1}};
      for (int q = 0; q < 4; ++q)
        if (count[q] > 0)
          next.push_back({bounds[q][0], bounds[q][1], bounds[q][2], bounds[q][3], start[q], start[q] + count[q]});
    }
    nodes.swap(next);
    if (!split_any) break;
  }
  out.reserve(nodes.size());
  for (const Node& nd : nodes) {
    std::uint32_t best = items[nd.begin];
    for (std::uint32_t k = nd.begin; k < nd.end; ++k)
      if (corners[items[k]].score > corners[best].score) best = items[k];
    out.push_back(best);
  }
  // More nodes than wanted (the last round overshoots): keep the strongest.
  std::sort(out.begin(), out.end(), [&](std::size_t a, std::size_t b) { return corners[a].score > corners[b].score; });
  if (out.size() > wanted) out.resize(wanted);
  return out;
}

}  // namespace mcvio::fe
