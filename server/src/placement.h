#pragma once
// Placement and the per-device cache ledger (DESIGN.md §5 "Placement", TR §5.4). Plain logic, owned
// by the frontend thread: which device holds which series, how many bytes each uses against its
// budget, and which least-recently-used series to evict to make room. The device threads only carry
// out its decisions, in queue order, so the ledger is always what the devices will hold.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace vx::server {

class Placement {
public:
    explicit Placement(std::vector<std::uint64_t> budgets);

    struct Decision {
        int device = -1;
        bool resident = false;            ///< already there (or being loaded): nothing to do
        std::vector<std::string> evict;   ///< to drop first, least recently used first
    };

    /// Where series `id` goes (it takes bytesOnDevice[d] on device d): the device already holding it; else the device with the
    /// most free bytes, evicting its least recently used series (those no session has open first)
    /// until it fits. nullopt when no device's whole budget can hold it. Records the decision.
    std::optional<Decision> place(const std::string& id, const std::vector<std::uint64_t>& bytesOnDevice);

    /// The device holding `id`, or −1.
    int deviceOf(const std::string& id) const;
    /// Marks `id` used now (LRU order).
    void touch(const std::string& id);
    /// A session opened (+1) or closed (−1) `id`; series with sessions are evicted last.
    void addSessions(const std::string& id, int delta);
    /// The device reported the true size after loading; or the load failed (bytes = 0 → forget).
    void loaded(const std::string& id, std::uint64_t bytes);
    /// `device` reported that `id` now holds `bytes` there (more than recorded: a GPU renderer's
    /// per-launch buffers grow with its largest launch). Ignored where `id` is no longer resident
    /// on that device. The ledger may then exceed the budget; the next placement on the device
    /// evicts the excess too.
    void grew(const std::string& id, int device, std::uint64_t bytes);
    void forget(const std::string& id);

    std::uint64_t budget(int device) const { return mBudgets[std::size_t(device)]; }
    std::uint64_t used(int device) const;
    /// Series on `device`, least recently used first.
    std::vector<std::string> residents(int device) const;
    int deviceCount() const { return int(mBudgets.size()); }
    int sessionsOf(const std::string& id) const;

private:
    struct Resident {
        std::string id;
        int device = 0;
        std::uint64_t bytes = 0;
        std::uint64_t lastUse = 0;
    };
    std::vector<std::uint64_t> mBudgets;
    std::vector<Resident> mResidents;
    std::vector<std::pair<std::string, int>> mSessions;  // series id → open sessions
    std::uint64_t mClock = 0;
    Resident* findResident(const std::string& id);
    const Resident* findResident(const std::string& id) const;
};

}  // namespace vx::server
