#include "mcvio/frontend/quadtree.hpp"

#include <algorithm>
#include <deque>

namespace mcvio::fe {

namespace {
struct Node {
  float x0, y0, x1, y1;
  std::vector<std::size_t> items;
};
}  // namespace

std::vector<std::size_t> quadTreeSelect(const std::vector<Corner>& corners, std::size_t wanted, int width, int height) {
  std::vector<std::size_t> out;
  if (wanted == 0 || corners.empty()) return out;
  std::vector<Node> nodes(1);
  nodes[0] = {0.f, 0.f, static_cast<float>(width), static_cast<float>(height), {}};
  nodes[0].items.resize(corners.size());
  for (std::size_t i = 0; i < corners.size(); ++i) nodes[0].items[i] = i;

  // Split in rounds: each round splits every node holding two or more corners into its four
  // quadrants and drops empty children, until enough nodes exist or nothing can split.
  while (nodes.size() < wanted) {
    std::vector<Node> next;
    next.reserve(nodes.size() * 4);
    bool split_any = false;
    for (auto& n : nodes) {
      const bool tiny = n.x1 - n.x0 < 1.0f || n.y1 - n.y0 < 1.0f;
      if (n.items.size() < 2 || tiny) {
        next.push_back(std::move(n));
        continue;
      }
      split_any = true;
      const float mx = 0.5f * (n.x0 + n.x1), my = 0.5f * (n.y0 + n.y1);
      Node q[4] = {{n.x0, n.y0, mx, my, {}}, {mx, n.y0, n.x1, my, {}}, {n.x0, my, mx, n.y1, {}}, {mx, my, n.x1, n.y1, {}}};
      for (std::size_t i : n.items) {
        const Corner& c = corners[i];
        q[(c.x >= mx ? 1 : 0) + (c.y >= my ? 2 : 0)].items.push_back(i);
      }
      for (auto& c : q)
        if (!c.items.empty()) next.push_back(std::move(c));
    }
    nodes = std::move(next);
    if (!split_any) break;
  }
  out.reserve(nodes.size());
  for (const auto& n : nodes) {
    std::size_t best = n.items.front();
    for (std::size_t i : n.items)
      if (corners[i].score > corners[best].score) best = i;
    out.push_back(best);
  }
  // More nodes than wanted (the last round overshoots): keep the strongest.
  std::sort(out.begin(), out.end(), [&](std::size_t a, std::size_t b) { return corners[a].score > corners[b].score; });
  if (out.size() > wanted) out.resize(wanted);
  return out;
}

}  // namespace mcvio::fe
