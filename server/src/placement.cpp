#include "placement.h"

#include <algorithm>

namespace vx::server {

Placement::Placement(std::vector<std::uint64_t> budgets) : mBudgets(std::move(budgets)) {}

Placement::Resident* Placement::findResident(const std::string& id) {
    for (auto& r : mResidents)
        if (r.id == id) return &r;
    return nullptr;
}
const Placement::Resident* Placement::findResident(const std::string& id) const {
    for (const auto& r : mResidents)
        if (r.id == id) return &r;
    return nullptr;
}

std::uint64_t Placement::used(int device) const {
    std::uint64_t sum = 0;
    for (const auto& r : mResidents)
        if (r.device == device) sum += r.bytes;
    return sum;
}

int Placement::sessionsOf(const std::string& id) const {
    for (const auto& [s, n] : mSessions)
        if (s == id) return n;
    return 0;
}

std::optional<Placement::Decision> Placement::place(const std::string& id,
                                                   const std::vector<std::uint64_t>& bytesOnDevice) {
    if (Resident* r = findResident(id)) {
        r->lastUse = ++mClock;
        return Decision{r->device, true, {}};
    }
    int best = -1;
    std::uint64_t bestFree = 0;
    for (int d = 0; d < deviceCount(); ++d) {
        if (mBudgets[std::size_t(d)] < bytesOnDevice[std::size_t(d)]) continue;  // never fits
        const std::uint64_t u = used(d);
        const std::uint64_t free = mBudgets[std::size_t(d)] > u ? mBudgets[std::size_t(d)] - u : 0;
        if (best < 0 || free > bestFree) {
            best = d;
            bestFree = free;
        }
    }
    if (best < 0) return std::nullopt;
    const std::uint64_t bytes = bytesOnDevice[std::size_t(best)];
    Decision dec{best, false, {}};
    // Evict on that device: series no session has open first, each group least recently used first.
    std::vector<const Resident*> victims;
    for (const auto& r : mResidents)
        if (r.device == best) victims.push_back(&r);
    std::sort(victims.begin(), victims.end(), [this](const Resident* a, const Resident* b) {
        const bool ua = sessionsOf(a->id) > 0, ub = sessionsOf(b->id) > 0;
        return ua != ub ? !ua : a->lastUse < b->lastUse;
    });
    // Until the new series fits beside what stays: what the residents grew past the budget
    // (Placement::grew) goes too. bytes ≤ budget, so evicting every resident always ends it.
    std::uint64_t staying = used(best);
    for (const Resident* v : victims) {
        if (staying + bytes <= mBudgets[std::size_t(best)]) break;
        staying -= v->bytes;
        dec.evict.push_back(v->id);
    }
    for (const auto& e : dec.evict) forget(e);
    mResidents.push_back(Resident{id, best, bytes, ++mClock});
    return dec;
}

int Placement::deviceOf(const std::string& id) const {
    const Resident* r = findResident(id);
    return r ? r->device : -1;
}

void Placement::touch(const std::string& id) {
    if (Resident* r = findResident(id)) r->lastUse = ++mClock;
}

void Placement::addSessions(const std::string& id, int delta) {
    for (auto it = mSessions.begin(); it != mSessions.end(); ++it)
        if (it->first == id) {
            it->second += delta;
            if (it->second <= 0) mSessions.erase(it);
            return;
        }
    if (delta > 0) mSessions.emplace_back(id, delta);
}

void Placement::loaded(const std::string& id, std::uint64_t bytes) {
    if (bytes == 0) {
        forget(id);
        return;
    }
    if (Resident* r = findResident(id)) r->bytes = bytes;
}

void Placement::grew(const std::string& id, int device, std::uint64_t bytes) {
    Resident* r = findResident(id);
    if (r != nullptr && r->device == device && bytes > r->bytes) r->bytes = bytes;
}

void Placement::forget(const std::string& id) {
    mResidents.erase(std::remove_if(mResidents.begin(), mResidents.end(),
                                    [&](const Resident& r) { return r.id == id; }),
                     mResidents.end());
}

std::vector<std::string> Placement::residents(int device) const {
    std::vector<const Resident*> rs;
    for (const auto& r : mResidents)
        if (r.device == device) rs.push_back(&r);
    std::sort(rs.begin(), rs.end(), [](auto* a, auto* b) { return a->lastUse < b->lastUse; });
    std::vector<std::string> out;
    for (auto* r : rs) out.push_back(r->id);
    return out;
}

}  // namespace vx::server
