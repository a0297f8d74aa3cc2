// ScratchPool: a lease has its object to itself, objects given back are reused, and the pool's
// objects die with the pool (not with the threads that used them).
#include "io/scratch_pool.h"

#include <gtest/gtest.h>

#include <atomic>
#include <thread>
#include <vector>

namespace soffit {
namespace {

std::atomic<int> g_alive{0};

struct Counted {
  Counted() { g_alive.fetch_add(1); }
  ~Counted() { g_alive.fetch_sub(1); }
  int owner = -1;
};

TEST(ScratchPool, ReusesTheObjectGivenBackLast) {
  ScratchPool<Counted> pool;
  Counted* first = nullptr;
  {
    const ScratchPool<Counted>::Lease a = pool.Take();
    first = a.get();
  }
  EXPECT_EQ(pool.free_count(), 1u);
  const ScratchPool<Counted>::Lease b = pool.Take();
  EXPECT_EQ(b.get(), first);
  EXPECT_EQ(pool.free_count(), 0u);
}

TEST(ScratchPool, GivesConcurrentLeasesObjectsOfTheirOwn) {
  ScratchPool<Counted> pool;
  {
    const ScratchPool<Counted>::Lease a = pool.Take();
    const ScratchPool<Counted>::Lease b = pool.Take();
    EXPECT_NE(a.get(), b.get());
  }
  EXPECT_EQ(pool.free_count(), 2u);
}

TEST(ScratchPool, FreesItsObjectsWithThePoolAndOnClear) {
  const int before = g_alive.load();
  {
    ScratchPool<Counted> pool;
    { const auto a = pool.Take(), b = pool.Take(), c = pool.Take(); }
    EXPECT_EQ(g_alive.load() - before, 3);
    pool.Clear();
    EXPECT_EQ(g_alive.load() - before, 0);
    { const auto a = pool.Take(), b = pool.Take(); }
    EXPECT_EQ(g_alive.load() - before, 2);
  }
  EXPECT_EQ(g_alive.load() - before, 0);
}

// Many threads at once: no two leases share an object, and the pool keeps no more objects than
// were leased at once.
TEST(ScratchPool, NeverLendsOneObjectTwiceAtOnce) {
  constexpr int kThreads = 6;
  ScratchPool<Counted> pool;
  std::atomic<int> clashes{0};
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      for (int i = 0; i < 2000; ++i) {
        const ScratchPool<Counted>::Lease lease = pool.Take();
        if (lease->owner != -1) clashes.fetch_add(1);
        lease->owner = t;
        std::this_thread::yield();
        if (lease->owner != t) clashes.fetch_add(1);
        lease->owner = -1;
      }
    });
  }
  for (std::thread& th : threads) th.join();
  EXPECT_EQ(clashes.load(), 0);
  EXPECT_GE(pool.free_count(), 1u);
  EXPECT_LE(pool.free_count(), static_cast<size_t>(kThreads));
}

}  // namespace
}  // namespace soffit
