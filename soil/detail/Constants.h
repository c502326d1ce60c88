#pragma once
// Physical and mathematical constants, defined once for the whole project. SI units.
namespace soil {

constexpr double kPi = 3.14159265358979323846;
/// m/s^2, standard gravity (the DEM's default, the dozer's world, the soil's weight).
constexpr double kGravity = 9.81;

/// rad, of an angle in degrees.
constexpr double degToRad(double deg) { return deg * (kPi / 180.0); }

}  // namespace soil
