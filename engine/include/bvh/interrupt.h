// interrupt.h — the one poll for interruption of the engine's long loops. The bindings install
// a check of Python's pending signals for the duration of one call (InterruptScope); a loop
// calls check_interrupt() between bounded pieces of work (render bands, ray-setup and
// volume-setup bands, build phases, PLOC rounds, grid passes), which throws Interrupted when
// the check fires. Host code only: never called inside a device functor or an OpenMP region.
#pragma once

#include <cstdint>
#include <stdexcept>

namespace bvh {

// True when the running call should stop; the bindings' check also sets the Python error
// (KeyboardInterrupt for Ctrl-C) that the call then raises.
using InterruptPoll = bool (*)();

// Thrown by check_interrupt when the installed poll fires.
struct Interrupted : std::runtime_error {
    Interrupted() : std::runtime_error("interrupted") {}
};

// The poll installed on this thread (none: nothing interrupts).
inline thread_local InterruptPoll installed_interrupt_poll = nullptr;

// Installs `poll` on this thread while the scope lives (the previous one comes back after).
class InterruptScope {
public:
    explicit InterruptScope(InterruptPoll poll) : previous_(installed_interrupt_poll) {
        installed_interrupt_poll = poll;
    }
    ~InterruptScope() { installed_interrupt_poll = previous_; }
    InterruptScope(const InterruptScope&) = delete;
    InterruptScope& operator=(const InterruptScope&) = delete;

private:
    InterruptPoll previous_;
};

// Throws Interrupted when the installed poll says the call should stop.
inline void check_interrupt() {
    if (installed_interrupt_poll && installed_interrupt_poll()) throw Interrupted();
}

// Polls only after a step over at least kInterruptMinItems items (bricks, pixels), so that small
// calls never pay for a poll, which takes Python's lock.
constexpr int64_t kInterruptMinItems = int64_t(1) << 20;
inline void check_interrupt_after(int64_t items) {
    if (items >= kInterruptMinItems) check_interrupt();
}

// Work (samples, voxels, distance tests) between two polls of a banded loop: under a second on
// two cores.
constexpr double kInterruptBandWork = 64.0 * (1 << 20);

// Work units of classifying one voxel (the slab and per-brick classification passes).
constexpr double kClassifyWorkPerVoxel = 0.25;

// Items per band of a loop whose items cost `work_per_item` each, at least one.
inline int64_t interrupt_band(double work_per_item) {
    double items = kInterruptBandWork / (work_per_item > 1.0 ? work_per_item : 1.0);
    return items < 1.0 ? 1 : static_cast<int64_t>(items);
}

// Calls run(begin, end) over [0, n) in bands of `band` items, polling between bands.
template <class Run>
void run_banded(int64_t n, int64_t band, const Run& run) {
    for (int64_t begin = 0; begin < n; begin += band) {
        int64_t end = begin + band < n ? begin + band : n;
        run(begin, end);
        if (end < n) check_interrupt();
    }
}

}  // namespace bvh
