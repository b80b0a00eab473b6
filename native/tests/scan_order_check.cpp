// The block search's scan order and its shared search, on their own. For source counts from
// 1 to 70,000 (multiples of the group size and not), in source order and scattered, from
// random places: one cycle of slots must visit every source exactly once (the empty slots
// being the last group's), source_at(k) must be the source k single steps on, and a jump of
// k slots must land where k single steps do. Then random eligibility patterns (none, one,
// clusters, everything): the search must return the first eligible source in scan order
// (or -1 when there is none, after a whole cycle) — in the scattered tail, the first
// eligible source within 32 of the last pivot's entering source, then of its leaving
// source, before that — and the search shared with a partner thread must return the same
// arc and leave the scan at the same place.
// Then the shortlist's entries of tied arcs: each names its source, target and cost.
// Prints one line per case: "scan sources N stride S cycles C mismatches K".
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <vector>

#include "../src/pricing.hpp"

namespace {

struct Owner {  // what ScanPartner reads: the most violating entry of a source's list
  const std::vector<char>* eligible;
  int64_t best_in_list_of(int32_t i) const { return (*eligible)[i] ? int64_t(i) * 3 + 1 : -1; }
};

int64_t check_order(const di::ScanOrder& start, std::mt19937_64& rng) {
  int64_t bad = 0;
  di::ScanOrder o = start;
  std::vector<int32_t> seen(start.sources, 0), visit;
  int64_t empty = 0;
  for (int64_t k = 0; k < o.slots(); ++k) {
    const int32_t i = o.current();
    visit.push_back(i);
    if (i < 0) ++empty;
    else if (i >= o.sources) ++bad;
    else ++seen[i];
    o.step();
  }
  for (int32_t c : seen) bad += c != 1;
  bad += empty != o.slots() - o.sources;
  bad += o.group != start.group || o.offset != start.offset;  // a cycle ends where it began
  for (int t = 0; t < 64; ++t) {
    const int64_t k = std::uniform_int_distribution<int64_t>(0, o.slots() - 1)(rng);
    bad += start.source_at(k) != visit[k];
    di::ScanOrder jump = start;
    jump.step(k);
    bad += jump.current() != visit[k];
  }
  return bad;
}

// Searches from a random place, 300 of them, eligibility changing between them as pivots
// would change it; counts how many ran scattered.
int64_t check_search(int32_t n, std::vector<char>& eligible, std::mt19937_64& rng, int64_t& scattered) {
  int64_t bad = 0;
  di::Shortlist list;
  list.allocate(n, 1, 0);
  Owner owner{&eligible};
  auto best = [&](int32_t i) { return owner.best_in_list_of(i); };
  di::BlockSearchPricing alone, shared;
  alone.start_round(list), shared.start_round(list);
  const int64_t skip = std::uniform_int_distribution<int64_t>(0, alone.order().slots() - 1)(rng);
  alone.skip(skip), shared.skip(skip);
  di::ScanPartner<Owner> partner(owner);
  int32_t entering = -1, leaving = -1;  // the last pivot's ends, as the tests below make them
  for (int search = 0; search < 300; ++search) {
    int64_t expected = -1;
    const di::ScanOrder& order = alone.order();
    if (order.stride != 1)  // the tail: first the sources next to the last pivot's ends
      for (const int32_t centre : {entering, leaving}) {
        for (int32_t i = std::max(0, centre - 32); centre >= 0 && i <= std::min(n - 1, centre + 32) && expected < 0; ++i)
          if (eligible[i]) expected = int64_t(i) * 3 + 1;
        if (expected >= 0) break;
      }
    // Else the first eligible source in scan order from the current slot.
    for (int64_t k = 0; k < order.slots() && expected < 0; ++k) {
      const int32_t i = order.source_at(k);
      if (i >= 0 && eligible[i]) expected = int64_t(i) * 3 + 1;
    }
    scattered += order.stride != 1;
    const int64_t a = alone.find_entering_arc(list, best);
    const int64_t s = shared.find_entering_arc_shared(list, best, partner, 4);
    bad += a != expected || s != expected;
    bad += alone.order().group != shared.order().group || alone.order().offset != shared.order().offset;
    bad += alone.order().stride != shared.order().stride;
    if (a < 0) break;
    entering = static_cast<int32_t>(a / 3);
    leaving = std::uniform_int_distribution<int32_t>(-1, n - 1)(rng);  // -1: an arc to the root
    alone.pivoted(entering, leaving), shared.pivoted(entering, leaving);
    if (rng() % 2) eligible[a / 3] = 0;  // as a pivot would make it, sometimes
    if (rng() % 8 == 0) eligible[std::uniform_int_distribution<int32_t>(0, n - 1)(rng)] = 1;
  }
  return bad;
}

}  // namespace

int main() {
  std::mt19937_64 rng(12345);
  const int32_t sizes[] = {1, 2, 15, 16, 17, 100, 4095, 4096, 4097, 12000, 65536, 70001};
  int64_t total_bad = 0;
  for (int32_t n : sizes) {
    for (int scattered = 0; scattered < 2; ++scattered) {
      di::ScanOrder o;
      o.resize(n);
      if (scattered) o.scatter();
      int64_t bad = 0;
      const int cycles = 6;
      for (int c = 0; c < cycles; ++c) {
        di::ScanOrder start = o;
        start.step(std::uniform_int_distribution<int64_t>(0, o.slots() - 1)(rng));
        bad += check_order(start, rng);
      }
      std::printf("scan sources %d stride %d cycles %d mismatches %lld\n", n, o.stride, cycles, (long long)bad);
      total_bad += bad;
    }
  }
  // Searches: eligibility none, one, clustered runs, random sparse, everything.
  int64_t bad = 0, cases = 0, scattered = 0;
  for (int32_t n : {17, 4096, 12000, 70001}) {
    for (int pattern = 0; pattern < 5; ++pattern) {
      std::vector<char> eligible(n, 0);
      if (pattern == 1) eligible[std::uniform_int_distribution<int32_t>(0, n - 1)(rng)] = 1;
      if (pattern == 2)
        for (int c = 0; c < 5; ++c) {
          const int32_t at = std::uniform_int_distribution<int32_t>(0, n - 1)(rng);
          for (int32_t i = at; i < std::min(n, at + 40); ++i) eligible[i] = 1;
        }
      if (pattern == 3)
        for (auto& e : eligible) e = std::uniform_int_distribution<int>(0, 999)(rng) == 0;
      if (pattern == 4)
        for (auto& e : eligible) e = 1;
      bad += check_search(n, eligible, rng, scattered);
      ++cases;
    }
  }
  // The windows' edges: with the scan's own next source eligible too, a source 32 from the
  // last pivot's end enters first, and one 33 away does not.
  for (int32_t offset : {-33, -32, 32, 33}) {
    const int32_t n = 12000, centre = 5000;
    std::vector<char> eligible(n, 0);
    di::Shortlist list;
    list.allocate(n, 1, 0);
    Owner owner{&eligible};
    di::BlockSearchPricing search;
    search.start_round(list);
    while (search.order().stride == 1) {  // the tail begins once searches are long
      eligible[search.order().source_at(100)] = 1;
      const int64_t a = search.find_entering_arc(list, [&](int32_t i) { return owner.best_in_list_of(i); });
      eligible[a / 3] = 0;
    }
    search.pivoted(-1, centre);
    const int32_t next = search.order().current() >= 0 ? search.order().current() : search.order().source_at(1);
    eligible[next] = eligible[centre + offset] = 1;
    const int64_t a = search.find_entering_arc(list, [&](int32_t i) { return owner.best_in_list_of(i); });
    bad += a / 3 != (std::abs(offset) <= 32 ? centre + offset : next);
    ++cases;
  }
  // The tied arcs' entries follow the lists': entry first(sources) + k names tie k, whose
  // source owns [tie_begin[i], tie_begin[i + 1]) (sources with none in between, at the ends too).
  int64_t tie_bad = 0, tie_entries = 0;
  for (int32_t n : {1, 7, 300}) {
    di::Shortlist list;
    list.allocate(n, 2, 3);
    list.tie_begin.assign(1, 0);
    for (int32_t i = 0; i < n; ++i) {
      const int32_t count = std::uniform_int_distribution<int32_t>(0, 3)(rng) == 0 ? 2 : 0;
      for (int32_t q = 0; q < count; ++q) list.tie_target.push_back(i * 10 + q), list.tie_cost.push_back(i + 0.5 * q);
      list.tie_begin.push_back(static_cast<int32_t>(list.tie_target.size()));
    }
    for (int32_t i = 0; i < n; ++i) {
      for (int32_t q = 0; q < list.per_source; ++q) tie_bad += list.is_tie(list.first(i) + q) || list.source_of(list.first(i) + q) != i;
      for (int32_t k = list.tie_begin[i]; k < list.tie_begin[i + 1]; ++k, ++tie_entries) {
        const int64_t entry = static_cast<int64_t>(list.first(n)) + k;
        tie_bad += !list.is_tie(entry) || list.source_of(entry) != i || list.target_of(entry) != list.tie_target[k] ||
                   list.cost_of(entry) != list.tie_cost[k];
      }
    }
    list.allocate(n, 2, 3);
    tie_bad += !list.tie_begin.empty();  // a new list keeps no ties of the old
  }
  std::printf("tie entries %lld mismatches %lld\n", (long long)tie_entries, (long long)tie_bad);
  std::printf("search cases %lld scattered searches %lld mismatches %lld\n", (long long)cases, (long long)scattered,
              (long long)bad);
  return total_bad + bad + tie_bad == 0 ? 0 : 1;
}
