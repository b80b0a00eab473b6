// A rooted spanning tree kept as its Euler tour, cut into blocks that each carry one
// potential offset (the idea of Euler-tour trees; Tarjan 1997 applied them to the network
// simplex).
//
// The tour is a sequence of tokens: one per node v (the tour is "at" v), and two per tree
// arc, down(v) where the tour enters v from its parent and up(v) where it returns. The
// subtree of v is the run from down(v) to up(v). A pivot shifts the potentials of a whole
// subtree and re-hangs it elsewhere; with blocks of at most `capacity` tokens and one
// offset each, the shift is one addition per block and the re-hang a few splits and
// merges, so a pivot costs O(path + capacity + subtree / capacity) instead of O(subtree).
//
// The potential of node v is base[v] + offset(block of v's token); `base` is the caller's
// array, which the tour adjusts when it merges blocks. After build() every offset is zero.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

namespace di {

class BlockedEulerTour {
 public:
  explicit BlockedEulerTour(std::vector<double>& base) : base_(base) {}

  int32_t nodes() const { return nodes_; }
  double potential(int32_t v) const { return base_[v] + offset_[place_[v].block]; }

  // The tour of the tree in `parent` (parent[root] < 0, children in any order), in fresh
  // blocks with zero offsets. `visit(v)` is called for every node but the root, parents
  // before children. `capacity` 0 chooses ~sqrt(tokens)/4 (a pivot's splits and merges
  // cost ~capacity, its shift ~subtree / capacity).
  template <class Visit>
  void build(const std::vector<int32_t>& parent, int32_t root, Visit visit, int32_t capacity = 0) {
    nodes_ = static_cast<int32_t>(parent.size());
    capacity_ = capacity > 0 ? capacity : std::max<int32_t>(32, static_cast<int32_t>(std::sqrt(3.0 * nodes_) / 4.0));
    std::vector<int32_t> start(nodes_ + 1, 0), child(nodes_ > 0 ? nodes_ - 1 : 0);
    for (int32_t v = 0; v < nodes_; ++v)
      if (v != root) ++start[parent[v] + 1];
    for (int32_t v = 0; v < nodes_; ++v) start[v + 1] += start[v];
    std::vector<int32_t> next_child(start.begin(), start.end() - 1);
    for (int32_t v = 0; v < nodes_; ++v)
      if (v != root) child[next_child[parent[v]]++] = v;
    size_.clear(), next_.clear(), prev_.clear(), offset_.clear(), free_blocks_.clear(), tokens_.clear();
    place_.assign(3 * static_cast<size_t>(nodes_), {-1, -1});
    int32_t last = new_block();
    auto append = [&](int32_t token) {
      if (size_[last] == capacity_) {
        const int32_t b = new_block();
        link(last, b);
        last = b;
      }
      put(last, size_[last]++, token);
    };
    // Depth first; next_child now walks each node's children.
    for (int32_t v = 0; v < nodes_; ++v) next_child[v] = start[v];
    std::vector<int32_t> stack{root};
    append(root);
    while (!stack.empty()) {
      const int32_t v = stack.back();
      if (next_child[v] < start[v + 1]) {
        const int32_t c = child[next_child[v]++];
        append(down(c));
        visit(c);
        append(c);
        stack.push_back(c);
      } else {
        stack.pop_back();
        if (v != root) append(up(v));
      }
    }
  }

  // Re-hangs a subtree and shifts its potentials. `path` runs from the subtree's new root
  // q up to w, the node whose arc to its parent leaves the tree; the subtree of w is cut
  // out, re-rooted at q and hung from p (by the arc entering the tree, p -- q), and its
  // potentials move by `shift`. The caller updates its parent array itself.
  void rehang(const std::vector<int32_t>& path, int32_t p, double shift) {
    const int32_t w = path.back(), q = path.front();
    // Cut w's tour out, its down and up tokens in blocks of their own.
    split_before(down(w));
    const int32_t down_block = split_after(down(w));
    split_before(up(w));
    const int32_t up_block = split_after(up(w));
    const int32_t before = prev_[down_block], after = next_[up_block];
    link(before, after);
    // Re-root it at q: the tour rotated to start at q's token.
    const int32_t q_block = split_before(q);
    const int32_t first = next_[down_block], last = prev_[up_block];
    if (q_block != first) {
      const int32_t end_of_rest = prev_[q_block];
      link(down_block, q_block);
      link(last, first);
      link(end_of_rest, up_block);
    }
    for (int32_t b = next_[down_block]; b != up_block; b = next_[b]) offset_[b] += shift;
    // Along the path the arcs turn round: the tokens of path[h]'s arc to path[h+1] now
    // belong to path[h+1] (down and up swapped), and w's freed tokens become q's.
    const size_t arcs = path.size() - 1;
    path_down_.resize(arcs), path_up_.resize(arcs);
    for (size_t h = 0; h < arcs; ++h) path_down_[h] = place_[down(path[h])], path_up_[h] = place_[up(path[h])];
    put(down_block, 0, down(q));
    put(up_block, 0, up(q));
    for (size_t h = 0; h < arcs; ++h) {
      put(path_up_[h].block, path_up_[h].index, down(path[h + 1]));
      put(path_down_[h].block, path_down_[h].index, up(path[h + 1]));
    }
    // Insert it right after p's token (a place where the tour is at p).
    const int32_t p_block = split_after(p);
    const int32_t next = next_[p_block];
    link(p_block, down_block);
    link(up_block, next);
    merge_around(before);
    merge_around(down_block);
    merge_around(up_block);
    merge_around(first);
  }

  // Calls f(u) for every node in the subtree of v (v's own token included), in tour order.
  template <class F>
  void for_each_in_subtree(int32_t v, F f) const {
    Place at = place_[down(v)];
    const int32_t end = up(v);
    for (;;) {
      if (++at.index == size_[at.block]) at = {next_[at.block], 0};
      const int32_t token = tokens_[static_cast<size_t>(at.block) * capacity_ + at.index];
      if (token == end) return;
      if (token < nodes_) f(token);
    }
  }

  // For tests: the blocks in tour order from the one holding `first_token`, each within
  // capacity and linked both ways, every place matching its block's contents.
  struct BlockCheck {
    bool consistent = true;
    int64_t tokens = 0, blocks = 0, mergeable = 0;  // mergeable: adjacent pairs that would fit in one
  };
  BlockCheck check_blocks(int32_t first_token) const {
    BlockCheck out;
    int32_t b = place_[first_token].block;
    while (prev_[b] >= 0) b = prev_[b];
    for (; b >= 0; b = next_[b]) {
      ++out.blocks;
      if (size_[b] <= 0 || size_[b] > capacity_) out.consistent = false;
      if (next_[b] >= 0 && prev_[next_[b]] != b) out.consistent = false;
      if (next_[b] >= 0 && size_[b] + size_[next_[b]] <= capacity_) ++out.mergeable;
      for (int32_t k = 0; k < size_[b]; ++k) {
        const Place at = place_[block_tokens(b)[k]];
        if (at.block != b || at.index != k) out.consistent = false;
      }
      out.tokens += size_[b];
      if (out.blocks > static_cast<int64_t>(size_.size())) return out.consistent = false, out;  // a cycle
    }
    return out;
  }

 private:
  struct Place {
    int32_t block, index;
  };
  std::vector<double>& base_;
  int32_t nodes_ = 0, capacity_ = 64;
  std::vector<Place> place_;     // per token: node v, down(v) = N + v, up(v) = 2N + v
  std::vector<int32_t> tokens_;  // block b's tokens at [b * capacity_, b * capacity_ + size_[b])
  std::vector<int32_t> size_, next_, prev_, free_blocks_;
  std::vector<double> offset_;
  std::vector<Place> path_down_, path_up_;  // scratch for rehang

  int32_t down(int32_t v) const { return nodes_ + v; }
  int32_t up(int32_t v) const { return 2 * nodes_ + v; }
  int32_t* block_tokens(int32_t b) { return tokens_.data() + static_cast<size_t>(b) * capacity_; }
  const int32_t* block_tokens(int32_t b) const { return tokens_.data() + static_cast<size_t>(b) * capacity_; }

  int32_t new_block() {
    int32_t b;
    if (!free_blocks_.empty()) {
      b = free_blocks_.back();
      free_blocks_.pop_back();
    } else {
      b = static_cast<int32_t>(size_.size());
      size_.push_back(0), next_.push_back(-1), prev_.push_back(-1), offset_.push_back(0.0);
      tokens_.resize(tokens_.size() + capacity_);
    }
    size_[b] = 0, next_[b] = prev_[b] = -1, offset_[b] = 0.0;
    return b;
  }
  void put(int32_t b, int32_t k, int32_t token) {
    block_tokens(b)[k] = token;
    place_[token] = {b, k};
  }
  void link(int32_t a, int32_t b) {  // a then b (either may be -1)
    if (a >= 0) next_[a] = b;
    if (b >= 0) prev_[b] = a;
  }
  // Makes `token` the first of its block (the tokens from it on move to a new block with
  // the same offset, so no potential changes); returns that block.
  int32_t split_before(int32_t token) {
    const Place at = place_[token];
    if (at.index == 0) return at.block;
    const int32_t b = new_block();
    offset_[b] = offset_[at.block];
    const int32_t count = size_[at.block] - at.index;
    for (int32_t k = 0; k < count; ++k) put(b, k, block_tokens(at.block)[at.index + k]);
    size_[b] = count;
    size_[at.block] = at.index;
    link(b, next_[at.block]);
    link(at.block, b);
    return b;
  }
  // Makes `token` the last of its block; returns that block.
  int32_t split_after(int32_t token) {
    const Place at = place_[token];
    if (at.index + 1 < size_[at.block]) split_before(block_tokens(at.block)[at.index + 1]);
    return at.block;
  }
  // Moves the block after b into b when both fit in one; the moved nodes' base potentials
  // take the difference of the two offsets, so no potential changes.
  void merge_next(int32_t b) {
    const int32_t y = next_[b];
    if (y < 0 || size_[b] + size_[y] > capacity_) return;
    const double d = offset_[y] - offset_[b];
    const int32_t at = size_[b], count = size_[y];
    for (int32_t k = 0; k < count; ++k) {
      const int32_t token = block_tokens(y)[k];
      if (token < nodes_) base_[token] += d;
      put(b, at + k, token);
    }
    size_[b] += count;
    link(b, next_[y]);
    size_[y] = -1;
    free_blocks_.push_back(y);
  }
  // Merges block b with its neighbours where they fit (b may be -1 or already merged).
  void merge_around(int32_t b) {
    if (b < 0 || size_[b] < 0) return;
    if (prev_[b] >= 0) {
      const int32_t a = prev_[b];
      merge_next(a);
      if (size_[b] < 0) b = a;
    }
    merge_next(b);
  }
};

}  // namespace di
