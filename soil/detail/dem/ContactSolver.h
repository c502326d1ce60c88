#pragma once
// The DEM contact solver: SPOOK-regularized Hertz normal rows, Coulomb friction on the disk,
// rolling resistance, speculative rows, solved by projected Gauss-Seidel.
//
// Derivation of the normal row (docs/design.md, "Contact law").
//   Hertz: F = k_n delta^(3/2), k_n = 4/3 E* sqrt(R*), potential U = 2/5 k_n delta^(5/2).
//   With phi = delta^(5/4) the potential is quadratic, U = phi^2 / (2 eps), eps = 5 / (4 k_n),
//   so SPOOK (Lacoursiere 2007) applies to phi: with impulse lambda_phi, Jacobian G_phi and the
//   constraint value g_phi = -phi (negative when overlapping),
//     G_phi v+ + 4 eps / (h^2 (1 + 4d)) lambda_phi = -(4/h) Ups g_phi + Ups G_phi v,
//     Ups = 1 / (1 + 4d), d = tau / h,  M (v+ - v) = h f + G_phi^T lambda_phi.
//   The chain rule gives G_phi = (5/4) delta^(1/4) G, with G the Jacobian of the plain overlap's
//   separation (G v = normal separation speed, > 0 opening). Dividing the row by (5/4) delta^(1/4)
//   and writing the plain-overlap impulse lambda = (5/4) delta^(1/4) lambda_phi:
//     G v+ + Sigma lambda = (4/h) Ups (4/5) delta + Ups G v,
//     Sigma = 4 eps_d / (h^2 (1 + 4d)),  eps_d = eps (4/5)^2 / sqrt(delta) = (4/5) / (k_n sqrt(delta)),
//   since phi / ((5/4) delta^(1/4)) = (4/5) delta. delta is floored at delta_f (eps_d finite at
//   touch). Signs: lambda >= 0 pushes the bodies apart; the right side grows with the overlap.
//   Where delta is evaluated: the row is linear in lambda, so eps_d is frozen over the step; the
//   overlap the step ends at is the consistent choice: min(delta - h G v, delta_reach), where
//   delta_reach = (delta^(5/2) + 5 m_eff u^2 / (4 k_n))^(2/5) is where Hertz would stop a contact
//   closing at u = -G v (energy balance). A resting contact keeps exactly delta. Evaluated at the
//   start-of-step delta instead, an opening contact is pushed with more force than Hertz gives at
//   the overlap it moves to, which gains energy at fine steps; and without the cap a contact
//   that arrives at touch at h = 1/60 would be judged by its zero overlap, nearly free of force,
//   and sink several Hertz peak overlaps in one step.
//   At rest (v = v+ = 0): Sigma lambda = (4/h) Ups (4/5) delta, i.e. 4 eps_d lambda / h^2 =
//   (16/5) delta / h, so F = lambda / h = (4/5) delta / eps_d = k_n delta^(3/2): exactly Hertz,
//   whatever h and d (the (1 + 4d) factors cancel).
//
// Speculative rows (gap g = -delta > 0): the right side -g/h of docs/design.md catches a closing
// contact at touch instead of letting it tunnel, but a rigid row (Sigma = 0) stops it exactly at
// touch, losing its approach speed at fine steps, and a row that lets it in freely creates Hertz
// energy from nothing. The row is instead backward Euler on the Hertz force at the end-of-step
// overlap x = -g - h G v+:  lambda = h k_n max(0, x)^(3/2), i.e. "G v+ >= -g/h" softened by
// Hertz. Each sweep solves that scalar equation exactly (Newton from an upper bound; the left
// side is convex and increasing): no impulse unless the contact closes within the step, stiff
// where h >> t_c, soft for a body resting at touch (it sinks into a SPOOK row next step), and,
// being implicit Euler on a convex potential, never adding energy.
//
// Friction: two tangent rows with target relative velocity 0, the pair projected on the disk
// |lambda_t| <= mu lambda_n. Rolling resistance: two angular rows on the tangent components of
// the relative angular velocity, projected on |lambda_r| <= mu_r R* lambda_n. Twisting (with
// DemSettings::twistingFriction, else free): one angular row on the normal component, |lambda_tw| <= (3 pi / 16) mu a lambda_n with the Hertz
// contact radius a = sqrt(R* delta): the torque of Coulomb friction over the whole contact disk
// under Hertz's pressure (Lubkin 1951; the sphere-on-plane test checks the spin-down rate).
//
// PGS: rows in contact order (sorted by key, see Narrowphase.h); per contact normal, friction,
// rolling and twisting; sweeps alternate direction (one direction calms a tall column but steepens
// the LIGGGHTS pile by 3.8 deg: docs/dem.md, "Sweep order and twisting"); warm start from last
// step's impulses matched by key.
//
// Nonsmooth nonlinear conjugate gradient (Silcowitz, Niebe and Erleben 2010, "A nonsmooth
// nonlinear conjugate gradient method for interactive contact force problems"): the PGS sweep is
// the nonlinear map x_{k+1} = PGS(x_k); with its step s_k = x_{k+1} - x_k, the iterate moves on by
// beta p_k, beta = |s_{k+1}|^2 / |s_k|^2 (Fletcher-Reeves), p_{k+1} = beta p_k + s_{k+1}, and the
// direction is dropped (restart) where beta > 1. The norm weighs each row by its effective mass
// (|ds|^2 / m: an energy), so normal, friction and rolling rows count alike. The moved iterate is
// projected back on lambda_n >= 0 and the disks, and the bodies take the projected change.
//
// Layout. Every contact is a sphere's: its point lies on the normal through the sphere's centre,
// x_a - l_a n (and x_b - l_b n), so the normal row has no angular part and the tangent and
// rolling rows are 2-D vectors in the contact plane with equal, decoupled effective masses
// (K = m_a^-1 + l_a^2 I_a^-1 + ...). A row therefore stores n and two lever arms instead of
// tangent bases and nine angular Jacobians, and the friction and rolling impulses are world
// vectors in the plane, which is also how the warm start keeps them. A sweep reads per contact
// one 128-byte row (read-only: its cache lines are never written back) and one 56-byte impulse
// record (read and written), and the bodies from one 64-byte record each (velocities and
// inverse masses), not from four arrays; the key and the tools' motions lie apart.
#include <vector>

#include "soil/detail/Tool.h"
#include "soil/detail/dem/DemSettings.h"
#include "soil/detail/dem/DemState.h"
#include "soil/detail/dem/Narrowphase.h"

namespace soil {

/// One contact's rows as the sweeps read them: written when the rows are built, read-only in
/// the sweeps, two cache lines. The impulses the sweeps write are in SolverScratch::impulses and
/// what only building and reporting need (the key) in SolverScratch::others.
struct alignas(64) ContactRows {
  Eigen::Vector3d n;          // unit normal, towards a
  double la = 0.0, lb = 0.0;  // m, contact point = x_a - la n = x_b - lb n (signed)
  double massN = 0.0;         // kg, 1 / (G M^-1 G^T + Sigma) of the normal row
  // SPOOK rows (gap < 0): Sigma, s/kg. Speculative rows (gap >= 0) have Sigma = 0 and keep
  // h k_n (N s / m^1.5) here instead.
  double sigmaOrHertz = 0.0;
  double rhsN = 0.0;          // m/s, right side plus the boundary's own normal speed
  double gap = -1.0;          // m, gap g of a speculative row; < 0 for a SPOOK row
  double massT = 0.0;         // kg, each tangent row
  double massR = 0.0;         // kg m^2, each rolling row
  double rollingLimit = 0.0;  // m, mu_r R*
  double mu = 0.0;            // -, the pair's Coulomb coefficient
  double twistLimit = 0.0;    // m, (3 pi / 16) mu a, a = sqrt(R* delta)
  int a = 0;                  // particle index
  int b = -1;                 // particle index; -1 a static boundary, -2 - i the tool of motions[i]
};

static_assert(sizeof(ContactRows) == 128, "a row is two cache lines");

/// The index into SolverScratch::motions of a tool row, -1 for any other row.
inline int motionOf(const ContactRows& r) { return r.b < -1 ? -2 - r.b : -1; }

/// A moving boundary's velocity at one contact (tools only; static boundaries have none).
struct BoundaryMotion {
  Eigen::Vector3d v;         // m/s, at the contact point
  Eigen::Vector3d w;         // rad/s
  double normalSpeed = 0.0;  // m/s, n . v
  int tool = 0;
};

/// A body as the sweeps see it: one cache line.
struct alignas(64) SolverBody {
  Eigen::Vector3d v;  // m/s
  double invMass;     // 1/kg
  Eigen::Vector3d w;  // rad/s
  double invInertia;  // 1/(kg m^2)
};

/// One contact's impulses (normal, friction, rolling): the solution, and as a vector of the
/// nonsmooth CG.
struct RowImpulse {
  double n = 0.0;                               // N s
  Eigen::Vector3d t = Eigen::Vector3d::Zero();  // N s
  Eigen::Vector3d r = Eigen::Vector3d::Zero();  // N m s
};

/// Per-step solver storage, kept by the world to reuse its memory (rebuilt every step, no
/// allocation once the vectors have grown to the scene's size).
struct SolverScratch {
  std::vector<ContactRows> rows;        // [contacts]
  std::vector<RowImpulse> impulses;     // [contacts] the sweeps' solution
  std::vector<std::uint32_t> others;    // [contacts] low half of each key (see Narrowphase.h)
  std::vector<BoundaryMotion> motions;  // [tool contacts]
  std::vector<SolverBody> bodies;       // [N]
  std::vector<RowImpulse> step;         // [contacts] nonsmooth CG: the last sweep's change
  std::vector<RowImpulse> direction;    // [contacts] nonsmooth CG: the search direction
  bool recordResiduals = false;         // fill `residuals` (studies only)
  std::vector<double> residuals;        // [sweeps] each sweep's residual, when recorded
};

struct SolveResult {
  double residual = 0.0;  ///< m/s, largest normal-row velocity change of the last sweep
  int iterations = 0;
  int restarts = 0;  ///< nonsmooth CG: sweeps whose step grew (direction dropped)
};

/// Builds rows from contacts (velocities in `state` are the start-of-step ones; gravity is not yet
/// applied), loads the bodies with those velocities plus gravity, and applies the warm start.
void prepareRows(const std::vector<Contact>& contacts, const std::vector<ToolShape>& tools, double h,
                 const DemSettings& settings, const DemState& state, SolverScratch& scratch);

/// Runs the sweeps, writes the bodies' velocities back into state and stores the impulses in
/// state.warmStart.
SolveResult solveRows(SolverScratch& scratch, double h, const DemSettings& settings, DemState& state);

}  // namespace soil
