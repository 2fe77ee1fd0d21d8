/// @file grid/array3.h
/// Dense 3D array, x fastest: a(i,j,k) = data[i + nx*(j + ny*k)]. Indices are size_t inside so
/// large grids cannot overflow an int.
#pragma once
#include <span>
#include <vector>

#include "flipsim/core/error.h"
#include "flipsim/core/types.h"

namespace flipsim {

template <class T>
class Array3 {
  public:
    Array3() = default;
    explicit Array3(Index3 n, T init = T{}) : n_(n), data_(n.count(), init) {}

    void resize(Index3 n, T init = T{}) {
        n_ = n;
        data_.assign(n.count(), init);
    }
    void fill(T v) { std::fill(data_.begin(), data_.end(), v); }
    void swap(Array3& o) noexcept {
        std::swap(n_, o.n_);
        data_.swap(o.data_);
    }

    T& operator()(int i, int j, int k) {
        FLIPSIM_DCHECK(in_bounds(i, j, k));
        return data_[flat(i, j, k)];
    }
    const T& operator()(int i, int j, int k) const {
        FLIPSIM_DCHECK(in_bounds(i, j, k));
        return data_[flat(i, j, k)];
    }
    T& operator[](size_t f) { return data_[f]; }
    const T& operator[](size_t f) const { return data_[f]; }

    bool in_bounds(int i, int j, int k) const {
        return i >= 0 && j >= 0 && k >= 0 && i < n_.x && j < n_.y && k < n_.z;
    }
    size_t flat(int i, int j, int k) const { return flat_index(n_, i, j, k); }
    Index3 size() const { return n_; }
    size_t count() const { return data_.size(); }
    std::span<T> span() { return data_; }
    std::span<const T> span() const { return data_; }
    T* data() { return data_.data(); }
    const T* data() const { return data_.data(); }

  private:
    Index3 n_{};
    std::vector<T> data_;
};

}  // namespace flipsim
