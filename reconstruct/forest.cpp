#include "reconstruct/forest.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "reconstruct/polygon_util.hpp"

namespace lamina::reconstruct {

Forest build_forest(std::vector<Contour>& contours) {
  const std::size_t n = contours.size();
  Forest forest;
  forest.nodes.resize(n);
  std::vector<BoundingBox> boxes(n);
  for (std::size_t i = 0; i < n; ++i) {
    forest.nodes[i].contour = i;
    forest.nodes[i].area = std::abs(signed_area(contours[i].points));
    boxes[i] = bounding_box(contours[i].points);
  }
  // Largest first: a container is always larger than what it contains.
  std::vector<std::size_t> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return forest.nodes[a].area > forest.nodes[b].area; });
  for (std::size_t k = 0; k < n; ++k) {
    const std::size_t j = order[k];
    // The smallest container is the last one in `order` before j that holds
    // j's first point (contours do not cross, so one point decides).
    for (std::size_t m = k; m-- > 0;) {
      const std::size_t i = order[m];
      if (!boxes[i].contains(boxes[j])) continue;
      if (point_in_polygon(contours[j].points[0], contours[i].points)) {
        forest.nodes[j].parent = static_cast<int>(i);
        break;
      }
    }
  }
  // Depths in container-first order: a parent is processed before its children.
  for (std::size_t j : order) {
    ForestNode& node = forest.nodes[j];
    if (node.parent < 0) {
      node.depth = 0;
      forest.roots.push_back(j);
    } else {
      node.depth = forest.nodes[static_cast<std::size_t>(node.parent)].depth + 1;
      forest.nodes[static_cast<std::size_t>(node.parent)].children.push_back(j);
    }
    node.kind = node.depth % 2 == 0 ? WallKind::kOuter : WallKind::kHole;
    // Material on the left: outer walls counter-clockwise, holes clockwise.
    const bool ccw = signed_area(contours[j].points) > 0;
    if (ccw != (node.kind == WallKind::kOuter)) std::reverse(contours[j].points.begin(), contours[j].points.end());
  }
  std::sort(forest.roots.begin(), forest.roots.end());
  for (ForestNode& node : forest.nodes) std::sort(node.children.begin(), node.children.end());
  return forest;
}

double material_area(const Forest& forest) noexcept {
  double area = 0;
  for (const ForestNode& node : forest.nodes) area += node.kind == WallKind::kOuter ? node.area : -node.area;
  return area;
}

}  // namespace lamina::reconstruct
