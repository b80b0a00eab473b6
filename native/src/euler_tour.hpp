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
//
// A block's tokens sit anywhere in its `capacity` slots (from begin_[b] on), so a split
// moves the smaller side out and a merge moves the smaller block into the larger: every
// token moved is a write of its place, at a random address.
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
    nodes_ = static_cast<int32_t>(parent.size()), root_ = root;
    capacity_ = capacity > 0 ? capacity : std::max<int32_t>(32, static_cast<int32_t>(std::sqrt(3.0 * nodes_) / 4.0));
    std::vector<int32_t> start(nodes_ + 1, 0), child(nodes_ > 0 ? nodes_ - 1 : 0);
    for (int32_t v = 0; v < nodes_; ++v)
      if (v != root) ++start[parent[v] + 1];
    for (int32_t v = 0; v < nodes_; ++v) start[v + 1] += start[v];
    std::vector<int32_t> next_child(start.begin(), start.end() - 1);
    for (int32_t v = 0; v < nodes_; ++v)
      if (v != root) child[next_child[parent[v]]++] = v;
    size_.clear(), begin_.clear(), next_.clear(), prev_.clear(), offset_.clear(), free_blocks_.clear(), tokens_.clear();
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

  // Folds every block's offset away without moving a token: the root's potential becomes
  // base[root] (the caller's to set), and `visit(v)` is called for every other node,
  // parents before children (at v's down token: a node's token itself can sit after its
  // children's once re-hangs have rotated the tour), and must set base[v] to v's
  // potential; the offsets are then zero. (A rebuild would write every token and its
  // place again.)
  template <class Visit>
  void clear_offsets(Visit visit) {
    int32_t b = place_[root_].block;
    while (prev_[b] >= 0) b = prev_[b];
    for (; b >= 0; b = next_[b]) {
      offset_[b] = 0.0;
      const int32_t* t = block_tokens(b);
      for (int32_t k = begin_[b], e = begin_[b] + size_[b]; k < e; ++k)
        if (t[k] >= nodes_ && t[k] < 2 * nodes_) visit(t[k] - nodes_);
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
    const int32_t first = next_[down_block], last = prev_[up_block];  // read after q's split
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
    put(down_block, begin_[down_block], down(q));
    put(up_block, begin_[up_block], up(q));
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
      if (++at.index == begin_[at.block] + size_[at.block]) at = {next_[at.block], begin_[next_[at.block]]};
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
      if (size_[b] <= 0 || begin_[b] < 0 || begin_[b] + size_[b] > capacity_) out.consistent = false;
      if (next_[b] >= 0 && prev_[next_[b]] != b) out.consistent = false;
      if (next_[b] >= 0 && size_[b] + size_[next_[b]] <= capacity_) ++out.mergeable;
      for (int32_t k = begin_[b]; k < begin_[b] + size_[b]; ++k) {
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
  int32_t nodes_ = 0, root_ = -1, capacity_ = 64;
  std::vector<Place> place_;     // per token: node v, down(v) = N + v, up(v) = 2N + v
  std::vector<int32_t> tokens_;  // block b's slots at [b * capacity_, (b + 1) * capacity_)
  std::vector<int32_t> size_, begin_, next_, prev_, free_blocks_;  // block b: slots [begin_, begin_ + size_)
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
      size_.push_back(0), begin_.push_back(0), next_.push_back(-1), prev_.push_back(-1), offset_.push_back(0.0);
      tokens_.resize(tokens_.size() + capacity_);
    }
    size_[b] = 0, begin_[b] = 0, next_[b] = prev_[b] = -1, offset_[b] = 0.0;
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
  // Moves `count` tokens from slot `from` of block `src` to slot `to` of block `dst`; a
  // node's base potential takes the difference of the two offsets, so no potential changes.
  void move_tokens(int32_t src, int32_t from, int32_t dst, int32_t to, int32_t count) {
    const double d = offset_[src] - offset_[dst];
    const int32_t* in = block_tokens(src) + from;
    if (src == dst && to > from) {  // sliding right within a block: back to front
      for (int32_t k = count; k-- > 0;) put(dst, to + k, in[k]);
      return;
    }
    for (int32_t k = 0; k < count; ++k) {
      const int32_t token = in[k];
      if (d != 0.0 && token < nodes_) base_[token] += d;
      put(dst, to + k, token);
    }
  }
  // Makes `token` the first of its block; returns that block. The side with fewer tokens
  // moves to a new block (the same offset, so no potential changes): the tokens before it
  // to the end of the new block's slots, or the tokens from it on to their start, so
  // either side keeps room next to its neighbour for a later merge.
  int32_t split_before(int32_t token) {
    const Place at = place_[token];
    const int32_t b = at.block, before = at.index - begin_[b], after = size_[b] - before;
    if (before == 0) return b;
    const int32_t fresh = new_block();
    offset_[fresh] = offset_[b];
    if (before <= after) {
      move_tokens(b, begin_[b], fresh, capacity_ - before, before);
      begin_[fresh] = capacity_ - before, size_[fresh] = before;
      begin_[b] += before, size_[b] = after;
      link(prev_[b], fresh);
      link(fresh, b);
      return b;
    }
    move_tokens(b, at.index, fresh, 0, after);
    size_[fresh] = after;
    size_[b] = before;
    link(fresh, next_[b]);
    link(b, fresh);
    return fresh;
  }
  // Makes `token` the last of its block; returns that block.
  int32_t split_after(int32_t token) {
    const Place at = place_[token];
    if (at.index + 1 < begin_[at.block] + size_[at.block]) split_before(block_tokens(at.block)[at.index + 1]);
    return place_[token].block;
  }
  // Joins block b and the block after it when both fit in one, moving the smaller into
  // the larger (sliding the larger's tokens within its slots when the room is on the
  // wrong side). Returns the block that holds both, or -1 when they stay apart.
  int32_t merge_next(int32_t b) {
    const int32_t y = next_[b];
    if (y < 0 || size_[b] + size_[y] > capacity_) return -1;
    if (size_[y] <= size_[b]) {  // y after b's tokens
      if (begin_[b] + size_[b] + size_[y] > capacity_) {
        move_tokens(b, begin_[b], b, 0, size_[b]);
        begin_[b] = 0;
      }
      move_tokens(y, begin_[y], b, begin_[b] + size_[b], size_[y]);
      size_[b] += size_[y];
      link(b, next_[y]);
      return release(y), b;
    }
    if (begin_[y] < size_[b]) {  // b before y's tokens
      move_tokens(y, begin_[y], y, capacity_ - size_[y], size_[y]);
      begin_[y] = capacity_ - size_[y];
    }
    move_tokens(b, begin_[b], y, begin_[y] - size_[b], size_[b]);
    begin_[y] -= size_[b], size_[y] += size_[b];
    link(prev_[b], y);
    return release(b), y;
  }
  void release(int32_t b) {
    size_[b] = -1;
    free_blocks_.push_back(b);
  }
  // Merges block b with its neighbours where they fit (b may be -1 or already merged).
  void merge_around(int32_t b) {
    if (b < 0 || size_[b] < 0) return;
    if (prev_[b] >= 0) {
      const int32_t joined = merge_next(prev_[b]);
      if (joined >= 0) b = joined;
    }
    merge_next(b);
  }
};

}  // namespace di
