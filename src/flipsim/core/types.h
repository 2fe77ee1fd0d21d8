/// @file core/types.h
/// Small value types shared by every stage: 3-vectors and 3-index triples.
#pragma once
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>

namespace flipsim {

template <class T>
struct Vec3 {
    T x{}, y{}, z{};
    constexpr Vec3() = default;
    constexpr Vec3(T x_, T y_, T z_) : x(x_), y(y_), z(z_) {}
    template <class U>
    constexpr explicit Vec3(const Vec3<U>& o) : x(T(o.x)), y(T(o.y)), z(T(o.z)) {}
    constexpr T& operator[](int a) { return a == 0 ? x : (a == 1 ? y : z); }
    constexpr T operator[](int a) const { return a == 0 ? x : (a == 1 ? y : z); }
    constexpr Vec3 operator+(const Vec3& o) const { return {x + o.x, y + o.y, z + o.z}; }
    constexpr Vec3 operator-(const Vec3& o) const { return {x - o.x, y - o.y, z - o.z}; }
    constexpr Vec3 operator-() const { return {-x, -y, -z}; }
    constexpr Vec3 operator*(T s) const { return {x * s, y * s, z * s}; }
    constexpr Vec3 operator/(T s) const { return {x / s, y / s, z / s}; }
    constexpr Vec3& operator+=(const Vec3& o) { x += o.x; y += o.y; z += o.z; return *this; }
    constexpr Vec3& operator-=(const Vec3& o) { x -= o.x; y -= o.y; z -= o.z; return *this; }
    constexpr Vec3& operator*=(T s) { x *= s; y *= s; z *= s; return *this; }
    constexpr bool operator==(const Vec3&) const = default;
};
template <class T> constexpr Vec3<T> operator*(T s, const Vec3<T>& v) { return v * s; }
template <class T> constexpr T dot(const Vec3<T>& a, const Vec3<T>& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
template <class T> T length(const Vec3<T>& a) { return std::sqrt(dot(a, a)); }

using Vec3f = Vec3<float>;
using Vec3d = Vec3<double>;

struct Index3 {
    int x = 0, y = 0, z = 0;
    constexpr int operator[](int a) const { return a == 0 ? x : (a == 1 ? y : z); }
    constexpr int& operator[](int a) { return a == 0 ? x : (a == 1 ? y : z); }
    constexpr bool operator==(const Index3&) const = default;
    constexpr size_t count() const { return size_t(x) * size_t(y) * size_t(z); }
};

/// Flat index of (i,j,k) in an x-fastest array of size n: i + nx·(j + ny·k).
constexpr size_t flat_index(const Index3& n, int i, int j, int k) {
    return size_t(i) + size_t(n.x) * (size_t(j) + size_t(n.y) * size_t(k));
}
/// Inverse of flat_index.
constexpr Index3 unflat_index(const Index3& n, size_t c) {
    return {int(c % size_t(n.x)), int((c / size_t(n.x)) % size_t(n.y)),
            int(c / (size_t(n.x) * size_t(n.y)))};
}

/// An end time that never comes (sources, sinks and force fields active for the whole run).
inline constexpr double kForever = std::numeric_limits<double>::infinity();

/// Half-open integer box [lo, hi) used for blocks of cells or faces.
struct Box3i {
    Index3 lo, hi;
};

}  // namespace flipsim
