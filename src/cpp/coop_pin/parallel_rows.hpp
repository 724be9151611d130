// Rows of a batch on worker threads, with no exception leaving a thread.
//
// An exception that leaves a std::thread's function calls std::terminate, which would take the
// Python interpreter down; so the row function is called inside a catch-all, and a failure marks
// the rows it covered through the caller's `fail(begin, end)` instead. The batched kernels
// (gaussDynamicsBatch, lemma3Terms) report per row through a status this way.
#pragma once

#include <algorithm>
#include <thread>
#include <vector>

#include <Eigen/Core>

namespace coop_pin
{
  namespace detail
  {
    /// rows(begin, end), or fail(begin, end) if it threw (fail must not throw).
    template<typename Rows, typename Fail>
    void guardedRows(const Rows & rows, const Fail & fail, Eigen::Index begin, Eigen::Index end) noexcept
    {
      try
      {
        rows(begin, end);
      }
      catch (...)
      {
        fail(begin, end);
      }
    }

    ///
    /// \brief Rows [0, B) split into `threads` contiguous ranges, range 0 on the calling thread and
    ///        the others on worker threads (each range's `rows` call makes its own scratch).
    ///
    /// \param[in] rows  rows(begin, end) computes rows [begin, end); it may throw, and should itself
    ///                  mark a single failed row (so that one bad row spares the others)
    /// \param[in] fail  fail(begin, end) marks rows [begin, end) failed when `rows` threw
    /// A worker that cannot be started runs its range on the calling thread.
    ///
    template<typename Rows, typename Fail>
    void parallelRows(Eigen::Index B, int threads, const Rows & rows, const Fail & fail)
    {
      const Eigen::Index nt = std::max<Eigen::Index>(1, std::min<Eigen::Index>(threads, B));
      std::vector<std::thread> pool;
      std::vector<Eigen::Index> unstarted; // ranges whose worker could not be started
      pool.reserve(std::size_t(nt));       // no reallocation (which could throw) once threads run
      unstarted.reserve(std::size_t(nt));
      for (Eigen::Index t = 1; t < nt; ++t)
      {
        try
        {
          pool.emplace_back(guardedRows<Rows, Fail>, std::cref(rows), std::cref(fail), t * B / nt, (t + 1) * B / nt);
        }
        catch (...) // std::system_error: no thread to be had
        {
          unstarted.push_back(t);
        }
      }
      guardedRows(rows, fail, 0, B / nt);
      for (const Eigen::Index t : unstarted)
        guardedRows(rows, fail, t * B / nt, (t + 1) * B / nt);
      for (auto & th : pool)
        th.join();
    }
  } // namespace detail
} // namespace coop_pin
