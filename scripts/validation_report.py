#!/usr/bin/python3
"""Writes the validation report (docs/validation.md and its plots) from what flipsim_validation
left in RESULTS: per case CASE.json (the table: measured, expected, bound, pass) and CASE.csv
(the time series). Exit status 1 when a case is missing or failed its bounds.

Usage: validation_report.py RESULTS OUT_MD [--machine TEXT]
       (the plots go to OUT_MD's folder, under validation/)
"""
import csv
import json
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

CASES = ["hydrostatic", "sloshing", "rotating_sphere", "poisson", "column_collapse", "dam_break_volume", "source_flux",
         "color_diffusion", "viscous_sloshing", "taylor_green", "viscous_slump", "laplace_pressure", "rayleigh_oscillation",
         "floating_bodies", "body_momentum", "friction_slope", "deforming_level", "viscous_body", "narrow_band"]

# What each case is, for the report (the numbers come from the run).
ABOUT = {
    "hydrostatic": "`scenes/still_tank.json`: a 32³ tank filled to 0.55 m (17.6 cells, so the surface lies "
                   "inside a cell), FLIP 0.95, 2 s. The particles must stay at rest and the pressure along the "
                   "tank's central column must be ρ g (h - y).",
    "sloshing": "A rectangular tank 1 m long, 0.5 m deep, 64 cells along it and a 4-cell slab across it "
                "(closed walls, so the flow is plane), started from a surface tilted by ±1 cm at the walls "
                "(81 % of it in the first mode). The liquid's centre of mass along the tank swings with "
                "the first mode; its period, from the zero crossings about the signal's least-squares line "
                "over 3.2 periods, is held to linear theory, ω² = g k tanh(k h), k = π/L, for FLIP 0.95 and "
                "APIC. The other transfers of the report's blend (PIC, FLIP 0.3, 0.6 and 1) are reported, "
                "with the amplitude ratio per period (1 for an inviscid liquid).",
    "rotating_sphere": "`scenes/rotating_sphere.json`: a ball of radius 0.25 m spinning at π rad/s about z "
                       "without gravity, 32³, 0.5 s. Only the transfers and the projection change its angular "
                       "momentum L = Σ m (x - c) × v (with APIC plus the part its affine velocities carry, Σ m Σ_a "
                       "(D_a C_a) × e_a, which the transfers conserve exactly; without it APIC's L reads up to "
                       "0.5 % high): Euler advection moves each particle along its own "
                       "velocity, which keeps r × v (RK2 bends the path but not the carried velocity, a "
                       "splitting loss of about (ω dt)²/2 a substep for every transfer), and density control "
                       "and the volume correction are off.",
    "poisson": "The ghost-fluid pressure solve alone on a manufactured solution: p = cos(k r) on a ball of "
               "radius 0.37 (k = π / 2R, so p = 0 on the sphere), max-norm error at 16³ ... 128³, against the "
               "first-order surface (p = 0 at air cell centres).",
    "column_collapse": "A column a = 2¼ in wide and n²a high (n² = 1 and 2) against the wall at x = 0, "
                       "released at t = 0 in a 4-cell slab, 20 cells across a, FLIP 0.95, against Martin & "
                       "Moyce (1952), Phil. Trans. R. Soc. A 244, 312-324: the surge front Z = z/a against "
                       "T = n t √(g/a) (Tables 1 and 2) and the residual height at the wall H = h/(n²a) "
                       "against τ = t √(g/a) (Tables 1 and 6). Their front clock is a normalisation that "
                       "starts before the gate is open (T = 1.19 at Z = 1.44 for n² = 2): solvers that "
                       "release the column at once reach Z = 1.44 about 0.25 earlier (Landet et al. 2018: "
                       "0.21-0.27), so the front is compared both as simulated and with T shifted by that "
                       "fixed 0.25 (never fitted). The table values are the means as transcribed in public "
                       "validation data sets (two independent transcriptions each, agreeing within 0.01).",
    "dam_break_volume": "`scenes/dam_break.json` at 32³ for 10 s: the liquid volume (from the particle "
                        "level set, as stats.csv's `liquid_volume`) against its value at t = 0, as users run it "
                        "(the frame-end volume correction on: it steers toward the start volume, so this holds "
                        "the whole mechanism) and, reported, without the correction: what the particles alone "
                        "keep (docs/method.md explains why they lose volume). The volume correction and the "
                        "density control run at fixed simulated times (`solver.upkeep_rate`), so the same bound "
                        "is held at 10, 24 and 60 frames a second.",
    "source_flux": "A source (`sources`): a cylinder of radius r = 0.08 m pointing down, its liquid leaving at "
                   "v = 2 m/s, into an empty tank 0.5 m square, 24 x 48 x 24 cells, 3 s. The liquid outside the "
                   "nozzle (the level set's volume, less the nozzle's own content π r² h) against the flux out of "
                   "it, π r² v t.",
    "color_diffusion": "Two liquids at rest side by side, red for x < 0.5 and blue beyond, with "
                       "`solver.color_diffusion` D = 0.01 m²/s: the red channel, averaged over the particles in "
                       "slabs one cell wide, against the solution of ∂c/∂t = D ∇²c for a step, "
                       "c = ½ erfc((x - ½) / 2√(D t)), at 0.25, 0.5 and 1 s, at 24³ and 48³.",
    "viscous_sloshing": "Viscosity (`liquids[].viscosity`, stages/viscosity.h) damping the sloshing tank's first "
                        "mode: the tank of the sloshing case, 0.507 m deep (the surface inside a cell), started flat "
                        "in the mode's potential flow (2 cm at the walls), APIC. Lamb (Hydrodynamics §348): only the "
                        "surface dissipates a potential flow over free-slip walls, so the amplitude falls as "
                        "exp(−2νk²t) at any depth. The solver damps the wave by itself too; the same run without "
                        "viscosity measures that, and the viscous part (rate − inviscid rate) is held to 2νk² at "
                        "ν = 1e-2 m²/s and reported at 1e-3 (where it is a tenth of the signal). Held with the "
                        "particle level set as the surface (`solver.level_set.surface_tolerance` 0); the tracked "
                        "surface, the default, damps this wave by itself about 20 times as fast (reported).",
    "taylor_green": "The Taylor–Green cell u = A sin(πx/L) cos(πy/L), v = −A cos(πx/L) sin(πy/L) (A = 5 cm/s, "
                    "L = 1 m) filling a closed free-slip box without gravity, 64 × 64 × 4 cells, APIC, 2 s at "
                    "60 frames/s: an exact Navier–Stokes solution there, whose velocity decays as "
                    "exp(−2νπ²t/L²). The rate is the least-squares slope of −ln A(t), A from the particles' "
                    "kinetic energy, at three ν.",
    "viscous_slump": "A 0.1 m cube (20 cells) released on the floor of a 0.3 × 0.15 × 0.3 m tank, APIC: the sag of "
                     "its top (the 99th percentile of the particle heights within 1 cm of its axis) in 0.5 s at "
                     "μ = 1000 Pa·s (a stiff paste: under 15 %), 10 Pa·s (honey: over 30 %) and water (μ = 0, "
                     "reported: it collapses and sloshes). The Stokes estimate of the slump, a height falling as "
                     "exp(−ρ g a t / (6 μ)), is quoted beside each.",
    "laplace_pressure": "Surface tension (`solver.surface_tension`, stages/surface_tension.h): a drop of radius "
                        "R = 1 cm at rest without gravity, σ = 0.0728 N/m, resolved by 8 and 16 cells across its radius, "
                        "0.2 s. The mean pressure over the cells more than two cells inside is held to the Laplace "
                        "pressure 2σ/R, and the largest particle speed (the parasitic currents of the discrete curvature) "
                        "to 0.2 √(σ/ρR): a wobble of the drop's l = 2 mode at that speed would be 7 % of R, under a cell. "
                        "FLIP 0.95 is held; PIC, which damps them, is reported.",
    "rayleigh_oscillation": "A drop of R = 1 cm started as an ellipsoid stretched by 8 % along y (its l = 2 mode), no "
                            "gravity, σ = 0.0728 N/m: the period of its elongation ⟨y²⟩ − (⟨x²⟩ + ⟨z²⟩)/2 against "
                            "Rayleigh's 2π √(ρR³ / (8σ)), held within 5 % at 12 cells across the radius and reported "
                            "at 8.",
    "floating_bodies": "Rigid bodies (`\"motion\": {\"type\": \"rigid\"}`, coupled in the pressure solve): balls of "
                       "R = 5 cm (4 cells) at ρ_w/2 and ρ_w/4 and a flat box 12 × 6 × 12 cm at ρ_w/2, each released 1 cm "
                       "above its draft in a 0.4 m tank filled to 0.2 m (32³), settle at Archimedes' heights: the half-density "
                       "ball's centre at the level, the quarter-density one's 0.347 R above it (the cap that holds a quarter of "
                       "its volume). A ball of 2 ρ_w dropped in sinks and rests on the floor. A cube of ρ_w/2 started 5° off "
                       "upright rolls over to a tilted pose (upright is unstable for densities between 0.21 and 0.79 of the "
                       "water's). The flat box's height is reported (a flat bottom between cell centres feels the pressure of "
                       "the centre above it: first order, up to half a cell with other offsets) and its uprightness held; balls "
                       "dropped from 10 cm are reported.",
    "body_momentum": "A neutrally buoyant ball (R = 4 cm) set moving at 4.1 cm/s inside a free ball of liquid (R = 12 cm), "
                     "no gravity, no wall touched, APIC, 32³: the total momentum of liquid and body over 1 s, through the "
                     "sudden start (the body setting its added mass, half the liquid it displaces, moving). The body pays "
                     "what the particles beside it received (docs/method.md, \"The body pays what the particles "
                     "received\"); without that the start lost 1.3 %.",
    "friction_slope": "Friction (`domain.friction`, `obstacles[i].friction`): a block of liquid released at the top of a "
                      "30° slope (a plane in a 2 m channel, 160 × 56 × 8 cells): how far its front runs in 0.5 s at "
                      "friction 0, 0.25, 0.5 and 1 (no slip), on the slope and the walls alike. Held: no slip runs out "
                      "less than 70 % as far as free slip.",
    "viscous_body": "Rigid bodies in a viscous liquid: the body's velocity is solved for with the liquid's in the viscous "
                    "step (no slip), so the viscous stress acts on it. A ball of 2 ρ_w (R = 2 cm, 3.2 cells) sinks through "
                    "a 0.2 m tank (32³) at μ = 20 and 40 Pa·s (Re < 0.1): Stokes drag is linear in μU whatever the walls, "
                    "so the speeds' ratio is held to 2 and each speed over the unbounded Stokes speed is reported. Then, "
                    "in zero gravity, a ball set moving inside a free ball of liquid of μ = 20 Pa·s (APIC): the total "
                    "momentum over 2 s, and the body's end velocity against P/(m_body + m_liquid).",
    "narrow_band": "Narrow-band FLIP (`solver.narrow_band`, docs/method.md): particles only within 4 cells of the "
                   "surface, the deep liquid carried by the grid, against the same runs with every particle. The Martin "
                   "& Moyce column (n² = 2, the column_collapse case's): its front with the band against without, and "
                   "against their data; its volume. A dam break down a 6 m channel (0.6 m column, 192 × 32 × 4 cells): "
                   "the front over 1 s, band against no band. The sloshing tank (the sloshing case's, FLIP 0.95): the "
                   "period of the surface's height difference between the two walls (the deep liquid has no particles "
                   "to average), held within 1 % of theory with the band. The dam break at 32³ over 10 s with the band: "
                   "the volume, held to 1 % as without.",
    "deforming_level": "A deforming obstacle (a mesh per frame, `\"path\": \"meshes/ball_{frame:04d}.obj\"`): a UV-sphere "
                       "mesh growing from 5 to 8 cm in radius over 1 s, submerged in a 0.4 m square tank 0.3 m deep (32³), "
                       "raises the level (the tracked surface away from the ball) by the volume it gains over the tank's "
                       "area, held within 3 % with the volume correction off; with it on (the default) reported.",
}

MM_FRONT = {1: [(0.43, 1.11), (0.62, 1.22), (0.80, 1.44), (0.97, 1.67), (1.14, 1.89), (1.29, 2.11), (1.45, 2.33),
                (1.62, 2.56), (1.76, 2.78), (1.93, 3.00), (2.07, 3.22), (2.24, 3.44), (2.40, 3.67), (2.54, 3.89),
                (2.71, 4.11)],
            2: [(0.41, 1.11), (0.84, 1.22), (1.19, 1.44), (1.43, 1.67), (1.63, 1.89), (1.83, 2.11), (1.98, 2.33),
                (2.20, 2.56), (2.32, 2.78), (2.51, 3.00), (2.65, 3.22), (2.83, 3.44), (2.97, 3.67), (3.11, 3.89),
                (3.33, 4.11)]}
MM_HEIGHT = {1: [(0.80, 0.89), (1.29, 0.78), (1.74, 0.67), (2.15, 0.56), (2.57, 0.44)],
             2: [(0.56, 0.94), (0.77, 0.89), (0.93, 0.83), (1.08, 0.78), (1.28, 0.72), (1.46, 0.67), (1.66, 0.61),
                 (1.84, 0.56), (2.00, 0.50), (2.21, 0.44)]}


def read_csv(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return {k: [float(r[k]) for r in rows] for k in rows[0]} if rows else {}


def plot(case, data, path):
    fig, ax = plt.subplots(figsize=(7.5, 3.8), dpi=100)
    if case == "hydrostatic":
        ax.semilogy(data["t"], [max(v, 1e-12) for v in data["max_speed"]], color="tab:blue")
        ax.axhline(1e-3, color="tab:red", ls="--", label="bound 1e-3 m/s")
        ax.set_xlabel("t (s)")
        ax.set_ylabel("max particle speed (m/s)")
        ax.legend()
    elif case == "sloshing":
        for k in data:
            if k != "t":
                label = k.replace("x_cm_", "").replace("_", " ").replace("apic 0", "APIC").replace("pic 0", "PIC")
                ax.plot(data["t"], [1000 * (v - 0.5) for v in data[k]], label=label.replace("flip", "FLIP"), lw=1.2)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("centre of mass x - L/2 (mm)")
        ax.legend(ncol=3, fontsize=8)
    elif case == "rotating_sphere":
        for k, label in (("L_apic", "APIC"), ("L_flip", "FLIP 0.95"), ("L_pic", "PIC"), ("L_apic_viscous", "APIC, μ = 10 Pa·s")):
            ax.plot(data["t"], data[k], label=label, marker="o", ms=3)
        ax.axhline(0.98, color="tab:red", ls="--", lw=0.8, label="APIC bounds")
        ax.axhline(1.02, color="tab:red", ls="--", lw=0.8)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("L(t) / L(0)")
        ax.legend()
    elif case == "poisson":
        n = data["n"]
        ax.loglog(n, data["error_ghost_fluid"], "o-", label="ghost fluid")
        ax.loglog(n, data["error_p0_in_air"], "s-", label="p = 0 in air cells")
        ref2 = [data["error_ghost_fluid"][0] * (n[0] / m) ** 2 for m in n]
        ref1 = [data["error_p0_in_air"][0] * (n[0] / m) for m in n]
        ax.loglog(n, ref2, "k:", lw=0.8, label="order 2")
        ax.loglog(n, ref1, "k--", lw=0.8, label="order 1")
        ax.set_xlabel("cells per axis")
        ax.set_ylabel("max |p - p_exact|")
        ax.legend()
    elif case == "column_collapse":
        fig.clf()
        axs = fig.subplots(1, 2)
        for n2, color in ((1, "tab:blue"), (2, "tab:orange")):
            sel = [i for i, v in enumerate(data["n2"]) if int(v) == n2]
            T = [data["T"][i] for i in sel]
            axs[0].plot(T, [data["Z"][i] for i in sel], color=color, lw=1, ls=":", label=f"n²={n2} as simulated")
            axs[0].plot([t + 0.25 for t in T], [data["Z"][i] for i in sel], color=color, lw=1.4,
                        label=f"n²={n2}, T + 0.25")
            axs[0].plot(*zip(*MM_FRONT[n2]), "o", color=color, ms=4, mfc="none", label=f"n²={n2} M&M")
            axs[1].plot([data["tau"][i] for i in sel], [data["H"][i] for i in sel], color=color, lw=1.4,
                        label=f"n²={n2}")
            axs[1].plot(*zip(*MM_HEIGHT[n2]), "o", color=color, ms=4, mfc="none", label=f"n²={n2} M&M")
        axs[0].set_xlabel("T = n t √(g/a)")
        axs[0].set_ylabel("front Z = z/a")
        axs[0].set_xlim(0, 3.5)
        axs[0].legend(fontsize=7)
        axs[1].set_xlabel("τ = t √(g/a)")
        axs[1].set_ylabel("height H = h/(n² a)")
        axs[1].set_xlim(0, 2.8)
        axs[1].legend(fontsize=7)
    elif case == "dam_break_volume":
        fig.clf()
        axs = fig.subplots(1, 2)
        axs[0].plot(data["t"], [100 * (v - 1) for v in data["volume_ratio"]])
        axs[0].axhline(1, color="tab:red", ls="--", lw=0.8, label="bound ±1 %")
        axs[0].axhline(-1, color="tab:red", ls="--", lw=0.8)
        axs[0].set_title("volume correction on (default)", fontsize=9)
        axs[1].plot(data["t"], [100 * (v - 1) for v in data["volume_ratio_uncorrected"]], color="tab:gray")
        axs[1].set_title("volume correction off (reported)", fontsize=9)
        for a in axs:
            a.set_xlabel("t (s)")
            a.set_ylabel("V(t)/V(0) - 1 (%)")
        axs[0].legend()
    elif case == "source_flux":
        ax.plot(data["t"], data["volume_out"], label="liquid out of the nozzle")
        ax.plot(data["t"], data["expected"], "k--", lw=0.9, label="π r² v t")
        ax.set_xlabel("t (s)")
        ax.set_ylabel("volume (m³)")
        ax.legend()
    elif case == "viscous_sloshing":
        for k in [k for k in data if k != "t"]:
            label = k.replace("x_cm_nu", "ν = ").replace("_tracked", ", tracked surface")
            ax.plot(data["t"], [1000 * (v - 0.5) for v in data[k]], label=label, lw=1.1)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("centre of mass x - L/2 (mm)")
        ax.legend(fontsize=8)
    elif case == "taylor_green":
        import math
        for k, nu in (("A_nu5e-3", 5e-3), ("A_nu2e-2", 2e-2), ("A_nu5e-2", 5e-2)):
            line, = ax.plot(data["t"], data[k], lw=1.4, label=f"ν = {nu:g}")
            a0 = data[k][0]
            ax.plot(data["t"], [a0 * math.exp(-2 * nu * math.pi ** 2 * t) for t in data["t"]], "k:", lw=0.9)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("amplitude A (m/s); dotted: exp(−2νπ²t)")
        ax.legend()
    elif case == "viscous_slump":
        for k, label in (("H_mu1000", "μ = 1000 Pa·s"), ("H_mu10", "μ = 10 Pa·s"), ("H_mu0", "water")):
            ax.plot(data["t"], data[k], label=label, marker="o", ms=2)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("height of the top (m)")
        ax.legend()
    elif case == "laplace_pressure":
        fig.clf()
        axs = fig.subplots(1, 2)
        expected = 2 * 0.0728 / 0.01
        axs[0].plot(data["t"][1:], data["p_8"][1:], label="R = 8 cells")
        axs[0].plot(data["t"][1:], data["p_16"][1:], label="R = 16 cells")
        axs[0].axhline(expected, color="k", ls="--", lw=0.8, label="2σ/R")
        axs[0].set_ylabel("mean pressure inside (Pa)")
        for k, label in (("u_8", "8 cells"), ("u_16", "16 cells"), ("u_8_pic", "8 cells, PIC"), ("u_16_pic", "16 cells, PIC")):
            axs[1].plot(data["t"], data[k], label=label)
        axs[1].set_ylabel("largest particle speed (m/s)")
        for a in axs:
            a.set_xlabel("t (s)")
            a.legend(fontsize=8)
    elif case == "rayleigh_oscillation":
        import math
        T = 2 * math.pi * math.sqrt(1000 * 0.01 ** 3 / (8 * 0.0728))
        ax.plot(data["t"], [1e6 * v for v in data["elongation_8"]], label="R = 8 cells")
        ax.plot(data["t"], [1e6 * v for v in data["elongation_12"]], label="R = 12 cells")
        a0 = 1e6 * data["elongation_8"][0]
        ax.plot(data["t"], [a0 * math.cos(2 * math.pi * t / T) for t in data["t"]], "k:", lw=0.9, label="Rayleigh's period")
        ax.set_xlabel("t (s)")
        ax.set_ylabel("elongation (mm²)")
        ax.legend(fontsize=8)
    elif case == "floating_bodies":
        for k, lab in [("ball_0.5", "ball, ρ_w/2"), ("ball_0.25", "ball, ρ_w/4"), ("ball_2", "ball, 2 ρ_w"), ("box_0.5", "flat box, ρ_w/2")]:
            ax.plot(data["t"], data[k], label=lab)
        ax2 = ax.twinx()
        ax2.plot(data["t"], data["cube_tilt"], "k:", label="cube tilt (°, right)")
        ax2.set_ylabel("cube tilt (°)")
        ax.set_xlabel("t (s)")
        ax.set_ylabel("centre height (m)")
        ax.legend(fontsize=8, loc="lower left")
        ax2.legend(fontsize=8, loc="lower right")
    elif case == "body_momentum":
        for k, lab in [("P_total", "liquid + body"), ("P_liquid", "liquid"), ("P_body", "body")]:
            ax.plot(data["t"], data[k], label=lab)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("|momentum| (kg·m/s)")
        ax.legend(fontsize=8)
    elif case == "viscous_body":
        t = data["t"]
        sink = [(a, b, c) for a, b, c in zip(t, data["v_mu20"], data["v_mu40"]) if b == b]
        ax.plot([x[0] for x in sink], [x[1] for x in sink], "o-", label="sinking speed, μ = 20 (m/s)")
        ax.plot([x[0] for x in sink], [x[2] for x in sink], "s-", label="sinking speed, μ = 40 (m/s)")
        stokes = 2 / 9 * 1000 * 9.81 * 0.02 ** 2
        ax.axhline(stokes / 20, color="C0", ls=":", lw=0.8, label="Stokes, μ = 20")
        ax.axhline(stokes / 40, color="C1", ls=":", lw=0.8, label="Stokes, μ = 40")
        ax.plot(t, data["v_body"], "C2-", label="free ball: body's speed (m/s)")
        ax.plot(t, data["v_common"], "k--", lw=0.8, label="P(0)/(m_body + m_liquid)")
        ax.set_xlabel("t (s)")
        ax.set_ylabel("speed (m/s)")
        ax.legend(fontsize=7)
    elif case == "narrow_band":
        ax.plot(data["T"], data["Z_all"], "k-", lw=1.2, label="front, every particle")
        ax.plot(data["T"], data["Z_band"], "C1--", lw=1.4, label="front, narrow band")
        ax.plot(*zip(*MM_FRONT[2]), "o", color="tab:blue", ms=4, mfc="none", label="Martin & Moyce (n² = 2)")
        ax.set_xlabel("T = n t √(g/a)")
        ax.set_ylabel("front Z = z/a")
        ax2 = ax.twinx()
        ax2.plot(data["T"], data["particle_share"], "C2:", label="particles kept (share)")
        ax2.set_ylabel("particles kept, share of all")
        ax2.set_ylim(0, 1)
        lines = ax.get_legend_handles_labels()
        lines2 = ax2.get_legend_handles_labels()
        ax.legend(lines[0] + lines2[0], lines[1] + lines2[1], fontsize=7, loc="upper left")
    elif case == "friction_slope":
        ax.plot(data["friction"], data["run_out"], "o-")
        ax.set_xlabel("friction")
        ax.set_ylabel("front run-out in 0.5 s (m)")
    elif case == "deforming_level":
        ax.plot(data["t"], [1000 * v for v in data["expected"]], "k-", lw=1, label="(V(t) − V₀)/A")
        ax.plot(data["t"], [1000 * v for v in data["rise_no_correction"]], label="volume correction off")
        ax.plot(data["t"], [1000 * v for v in data["rise_default"]], label="default")
        ax.set_xlabel("t (s)")
        ax.set_ylabel("level rise (mm)")
        ax.legend(fontsize=8)
    elif case == "color_diffusion":
        ax.plot(data["x"], data["c_exact"], "k-", lw=1, label="½ erfc((x - ½) / 2√(Dt)), t = 1 s")
        ax.plot(data["x"], data["c_24"], "o", ms=3, mfc="none", label="24³")
        ax.plot(data["x"], data["c_48"], ".", ms=4, label="48³")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("red channel")
        ax.legend()
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def fmt(x):
    if x is None:
        return ""
    if isinstance(x, float):
        return f"{x:.4g}"
    return str(x)


def main():
    args = sys.argv[1:]
    machine = ""
    if "--machine" in args:
        i = args.index("--machine")
        machine = args[i + 1]
        del args[i:i + 2]
    if len(args) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    results, out_md = args
    plots = os.path.join(os.path.dirname(os.path.abspath(out_md)), "validation")
    os.makedirs(plots, exist_ok=True)
    lines = ["# Validation", "",
             "Generated by `bash scripts/validation_report.sh` from a Release build (do not edit by hand: run it "
             "again). Each case is a scene and a small analysis in `tests/validation/validation.cpp`; "
             "`ctest --test-dir build -L validation` runs them as tests, and every held row below is a bound "
             "that test enforces.", ""]
    if machine:
        lines += [f"Machine: {machine}", ""]
    ok = True
    summary = ["| Case | Result | Wall time |", "|---|---|---|"]
    body = []
    for case in CASES:
        jpath = os.path.join(results, case + ".json")
        if not os.path.exists(jpath):
            print(f"validation_report: {jpath} is missing (run flipsim_validation {case})", file=sys.stderr)
            ok = False
            continue
        with open(jpath) as f:
            j = json.load(f)
        ok = ok and j["pass"]
        wall = next((n for n in j["notes"] if n.startswith("wall time")), "")
        summary.append(f"| [{j['title']}](#{case.replace('_', '-')}) | {'pass' if j['pass'] else '**FAIL**'} | "
                       f"{wall.replace('wall time ', '')} |")
        body += [f"## {j['title']}", "", f'<a id="{case.replace("_", "-")}"></a>', "", ABOUT[case], "",
                 "| Quantity | Measured | Expected | Bound | |", "|---|---|---|---|---|"]
        for r in j["rows"]:
            unit = f" {r['unit']}" if r["unit"] else ""
            verdict = "reported" if r["pass"] is None else ("pass" if r["pass"] else "**FAIL**")
            bound = "–" if r["pass"] is None else r["bound"]
            cells = [r["what"], f"{fmt(r['measured'])}{unit}", r["expected"], bound, verdict]
            body.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
        notes = [n for n in j["notes"] if not n.startswith("wall time")]
        if notes:
            body += [""] + [f"- {n}" for n in notes]
        png = f"validation/{case}.png"
        plot(case, read_csv(os.path.join(results, j["series"])), os.path.join(plots, case + ".png"))
        body += ["", f"![{j['title']}]({png})", ""]
    lines += summary + [""] + body
    with open(out_md, "w") as f:
        f.write("\n".join(lines) + "\n")
    print(f"validation_report: wrote {out_md} and {plots}/; {'every case met its bounds' if ok else 'a case FAILED'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
