#include "engine/crack/crack_skeleton.h"

#include <cstddef>
#include <set>
#include <utility>

namespace soffit {
namespace {

// Neighbours in circular order N, NE, E, SE, S, SW, W, NW.
constexpr int kDx[8] = {0, 1, 1, 1, 0, -1, -1, -1};
constexpr int kDy[8] = {-1, -1, 0, 1, 1, 1, 0, -1};

}  // namespace

void ThinZhangSuen(uint8_t* image, int w, int h, int64_t stride) {
  std::vector<uint8_t> m(static_cast<std::size_t>(w + 2) * (h + 2), 0);
  const int mw = w + 2;
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) m[(y + 1) * mw + x + 1] = image[y * stride + x] ? 1 : 0;
  }
  std::vector<int> removal;
  bool changed = true;
  while (changed) {
    changed = false;
    for (int pass = 0; pass < 2; ++pass) {
      removal.clear();
      for (int y = 1; y <= h; ++y) {
        for (int x = 1; x <= w; ++x) {
          const int i = y * mw + x;
          if (!m[i]) continue;
          uint8_t p[8];
          for (int k = 0; k < 8; ++k) p[k] = m[(y + kDy[k]) * mw + x + kDx[k]];
          int b = 0, a = 0;
          for (int k = 0; k < 8; ++k) {
            b += p[k];
            a += (!p[k] && p[(k + 1) % 8]) ? 1 : 0;
          }
          if (b < 2 || b > 6 || a != 1) continue;
          // p[0] N, p[2] E, p[4] S, p[6] W.
          if (pass == 0 ? (p[0] && p[2] && p[4]) || (p[2] && p[4] && p[6])
                        : (p[0] && p[2] && p[6]) || (p[0] && p[4] && p[6])) {
            continue;
          }
          removal.push_back(i);
        }
      }
      for (int i : removal) m[i] = 0;
      changed |= !removal.empty();
    }
  }
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) image[y * stride + x] = m[(y + 1) * mw + x + 1] ? 255 : 0;
  }
}

std::vector<SkeletonPiece> TraceSkeleton(const uint8_t* sk, const float* width, int w, int h,
                                         int64_t stride, int64_t win_x, int64_t win_y, int cx0,
                                         int cy0, int cx1, int cy1) {
  auto on = [&](int x, int y) { return x >= 0 && y >= 0 && x < w && y < h && sk[y * stride + x]; };
  auto in_core = [&](int x, int y) { return x >= cx0 && y >= cy0 && x < cx1 && y < cy1; };
  const int cw = cx1 - cx0, ch = cy1 - cy0;
  auto idx = [&](int x, int y) { return (y - cy0) * cw + (x - cx0); };
  // Per core pixel: 0 not skeleton, 1 line pixel, 2 node (end, junction, open or isolated).
  std::vector<uint8_t> kind(static_cast<std::size_t>(cw) * ch, 0);
  std::vector<uint8_t> open(kind.size(), 0);
  for (int y = cy0; y < cy1; ++y) {
    for (int x = cx0; x < cx1; ++x) {
      if (!on(x, y)) continue;
      int crossings = 0;
      bool outside = false;
      for (int k = 0; k < 8; ++k) {
        const bool a = on(x + kDx[k], y + kDy[k]);
        const bool b = on(x + kDx[(k + 1) % 8], y + kDy[(k + 1) % 8]);
        crossings += (!a && b) ? 1 : 0;
        outside |= a && !in_core(x + kDx[k], y + kDy[k]);
      }
      open[idx(x, y)] = outside;
      kind[idx(x, y)] = (crossings == 2 && !outside) ? 1 : 2;
    }
  }
  std::vector<uint8_t> visited(kind.size(), 0);
  std::set<std::pair<int, int>> node_links;  // node-to-node steps already traced
  std::vector<SkeletonPiece> pieces;

  auto push = [&](SkeletonPiece* piece, int x, int y) {
    piece->pixels.push_back({win_x + x, win_y + y});
    if (width != nullptr) piece->width_sum += width[y * w + x];
  };
  // The next pixel from (x, y), coming from (px, py), on a piece that started at node
  // (sx, sy) and has `length` pixels so far: another node first (a junction or an end
  // reached), then an unvisited line pixel (4-neighbours before diagonals, which walks the
  // staircases thinning leaves), and only then back to the start node, closing a loop — never
  // within the first steps, where a staircase next to the start would make a tiny false loop.
  auto next = [&](int x, int y, int px, int py, int sx, int sy, size_t length, int* nx, int* ny) {
    for (int pass = 0; pass < 3; ++pass) {
      for (int order = 0; order < 2; ++order) {
        for (int k = order; k < 8; k += 2) {  // even k: 4-neighbours; odd: diagonals
          const int qx = x + kDx[k], qy = y + kDy[k];
          if (!in_core(qx, qy) || kind[idx(qx, qy)] == 0 || (qx == px && qy == py)) continue;
          const bool node = kind[idx(qx, qy)] == 2;
          const bool start = qx == sx && qy == sy;
          const bool take = pass == 0   ? node && !start
                            : pass == 1 ? !node && !visited[idx(qx, qy)]
                                        : start && length >= 4;
          if (take) {
            *nx = qx;
            *ny = qy;
            return true;
          }
        }
      }
    }
    return false;
  };

  for (int y = cy0; y < cy1; ++y) {
    for (int x = cx0; x < cx1; ++x) {
      if (kind[idx(x, y)] != 2) continue;
      const int n = idx(x, y);
      bool any_neighbour = false;
      for (int k = 0; k < 8; ++k) {
        const int qx = x + kDx[k], qy = y + kDy[k];
        if (!in_core(qx, qy) || kind[idx(qx, qy)] == 0) continue;
        any_neighbour = true;
        const int q = idx(qx, qy);
        if (kind[q] == 2) {
          if (node_links.count({std::min(n, q), std::max(n, q)})) continue;
          node_links.insert({std::min(n, q), std::max(n, q)});
          SkeletonPiece piece;
          push(&piece, x, y);
          push(&piece, qx, qy);
          piece.open_front = open[n];
          piece.open_back = open[q];
          pieces.push_back(std::move(piece));
          continue;
        }
        if (visited[q]) continue;
        SkeletonPiece piece;
        push(&piece, x, y);
        piece.open_front = open[n];
        int px = x, py = y, cx = qx, cy = qy;
        while (true) {
          push(&piece, cx, cy);
          const int c = idx(cx, cy);
          if (kind[c] == 2) {
            piece.open_back = open[c];
            break;
          }
          visited[c] = 1;
          int nx, ny;
          if (!next(cx, cy, px, py, x, y, piece.pixels.size(), &nx, &ny)) break;
          px = cx;
          py = cy;
          cx = nx;
          cy = ny;
        }
        pieces.push_back(std::move(piece));
      }
      if (!any_neighbour) {  // an isolated pixel
        SkeletonPiece piece;
        push(&piece, x, y);
        piece.open_front = piece.open_back = open[n];
        pieces.push_back(std::move(piece));
      }
    }
  }
  // Loops without nodes.
  for (int y = cy0; y < cy1; ++y) {
    for (int x = cx0; x < cx1; ++x) {
      if (kind[idx(x, y)] != 1 || visited[idx(x, y)]) continue;
      SkeletonPiece piece;
      piece.closed = true;
      int px = -1, py = -1, cx = x, cy = y;
      while (true) {
        push(&piece, cx, cy);
        visited[idx(cx, cy)] = 1;
        int nx, ny;
        if (!next(cx, cy, px, py, -1, -1, piece.pixels.size(), &nx, &ny)) break;
        px = cx;
        py = cy;
        cx = nx;
        cy = ny;
      }
      pieces.push_back(std::move(piece));
    }
  }
  return pieces;
}

}  // namespace soffit
