"""Bench-level consistency and ranking of the aided filter (paper profile, seeded Monte Carlo).

One Monte Carlo of ``triangle-3-stops`` (the scenario's ``paper`` profile) over ``SEEDS``
(30, as the issue's benchmark), each seed driven and sensed once and navigated with every
aid set (:func:`bench.montecarlo.run_mc`), shared by all tests of the module:

* consistency: the run-averaged NEES of the position, velocity and attitude blocks and
  the NIS of every measurement type lie in the two-sided chi-square band (here a looser
  99 % band than the benchmark's 95 %);
* ranking: the median final horizontal error strictly decreases
  none > zupt > zupt+nhc > zupt+nhc+odo;
* static: a car standing 60 s with ZUPT/ZARU stays below 0.1 m 2drms.

Parts that the filter does not meet yet are marked ``xfail(strict=True)``: they turn into
failures (to be unmarked) as soon as they pass. Measured (30 seeds, 95 % band, MuJoCo 4.2.0):
NEES means 2.87 / 2.56 / 2.69 (position, velocity, attitude; 3 expected), 94 / 79 / 99 % of
the epochs in band; NIS means ZUPT 2.96 (3), ZARU 2.84 (3), NHC 1.23 (2), odometer 1.09 (1),
92 / 94 / 35 / 93 % in band (this module's 99 % band: velocity NEES 92.7 %, NIS ZUPT 98,
NHC 52, odometer 98 %). Since the ZUPT's sigma follows the car settling after it stops
(``ins.aids.zupt_sigmas``) the velocity reads 79 % instead of 76 % (99 %: 92.7 against
90.5 %), at rest 74 % instead of 65 %. The velocity passes this module's band since the
A/D's rest offsets are parameters of each standstill (``ins.errorstate``, "Rest offset";
before, a change of the bias at every start and stop: 95 / 75 / 100 % in the 95 % band,
88 % at 99 %).
With the odometer's speeds as white noise (before its tick rounding became a state,
``AidConfig.odo_noise``) the velocity read 64 % (99 %: 78 %) and the ZUPT
88 %; before the ZARU carried its noise's covariance with the attitude
(``ins.errorstate.filter_loop``) the ZUPT read 79 % (99 %: 92 %). The odometer's zero
readings amid zero readings are left out since ``AidConfig.odo_zero_run``: with them,
ZUPT 73 % and odometer 87 % (99 %: 86 and 92 %).
A NIS epoch is a time at which every seed has a fresh update of the type
(``bench.montecarlo.nis_epochs``). Paired by their index instead, the k-th ZUPT of one
seed met the k-th of another in a different stop, and the ZUPT read 84 % (99 %: 93 %):
within each stop its NIS rises from 1.9 at the first ZUPT to 3.9 at the seventh (the
vertical innovations, 2 mm/s over 0.4 s, stay while their predicted sigma falls from 1.8
to 1.3 mm/s), which that pairing averaged away. On the ``paper-matched`` profile (the
paper's error model exactly as the filter assumes it, no sensor chain) the same lines
failed before the ZUPT below (velocity 53 %; NIS ZUPT 0, NHC 76, odometer 88 % in band):
what fails them is the aids' models, not the chain.
The ZUPT: where the detector fires the car stands to 0.1 mm/s rms, and the old sigma (1.5
mm/s) gave a NIS of 0.39. A truthful sigma alone does not mend it: applied at every sample
the ZUPT then tests one step of the velocity integration, and the three-sample rule of the
point samples carries only 0.63 of a white sample's variance into one step (measured: the
horizontal innovations 0.5 of their variance); and an A/D that holds one code at rest has
no noise there at all (the paper's x accelerometer on seeds 1, 6, 8). Applied every 4th
sample, with the accelerometer noise at rest from the samples themselves and a sigma of
0.35 mm/s, its NIS was 2.85, but its innovations were correlated (lag 1 +0.18); every 8th
sample (0.4 s) at 0.4 mm/s they were white and the NIS 2.98. That sigma, four times the
car's, made up for a rest noise that was one sample's variance: the advance by the
channel delays interpolates the z accelerometer and halves that variance, not the density
the velocity integrates. Since the rest noise is the density (``ins.aids.rest_accel_noise``)
the ZUPT is at the car's 0.1 mm/s (``bench.trial.aiding_data``): velocity 72 -> 75 %, ZUPT
90 -> 91 %, and the same way on three more seed sets (``results/findings.md``, "The rest
noise as a density").
What is left: the additive velocity error carries the second order v psi^2/2 of the
heading error late in the run (velocity NEES 5-8 over the last lap; 3-4 since the NHC and
the odometer take its mean out, ``ins.measurements.body_velocity_second_order``; its
variance is in the reported covariance, ``ins.measurements.velocity_second_order_cov``,
which on seeds 31-60, 61-90 and 91-120 takes the velocity from 50 / 49 / 46 % of the epochs
in band to 75 / 79 / 75 %, and on these 30 seeds, whose heading draws are small, from 66 to
64 %), at rest the velocity claims too little (before the detector calls a standstill,
and the horizontal late in a stop), and the NHC's lateral sigma still exceeds its
innovations. These 30 seeds are also 30 draws of each run's
constant sensor errors: their z gyro scale errors have an rms of 0.83 % against the
model's 1 %, so the heading and the velocity across the track read low (per axis, e^2 /
sigma^2 0.65 and 0.59; the report's per-axis table).

Ranking: the observability-constrained ZUPT (``ins.measurements.zupt_model``) orders this
module's 30 seeds (zupt 2.090 > zupt+nhc 1.545 > zupt+nhc+odo 1.137 m; before it, with
the paper's ``H = [0 I 0]``, 1.831, 1.917 and 1.499 m: zupt and zupt+nhc did not order),
seeds 31-60 as well (2.270 > 1.915 > 1.139 m) and seeds 1-10 (2.745 > 1.405 > 0.772 m).
With the spaced, truthful ZUPT above: 2.193 > 1.284 > 1.222 m (seeds 1-30), 2.314 > 1.843 >
1.115 m (31-60), 2.778 > 1.186 > 0.815 m (1-10); with the second order's mean, 2.193 > 1.283
> 1.220 m (1-30) and 2.778 > 1.198 > 0.854 m (1-10); with the ZUPT every 0.4 s at 0.4 mm/s,
2.309 > 1.395 > 1.133 m (1-30) and 2.721 > 1.447 > 0.876 m (1-10); with the odometer's
zero runs left out, 2.309 > 1.395 > 1.134 m (1-30) and 2.721 > 1.447 > 0.887 m (1-10);
with the rest noise as a density and the ZUPT at 0.1 mm/s, 2.182 > 1.409 > 1.180 m (1-30)
and 2.827 > 1.360 > 0.909 m (1-10).
The seeds' final errors spread far more than the steps between the medians (before it, the
zupt+nhc less zupt difference had sd 1.6 m over 200 seeds), so the medians of 10 or 30
seeds are a weak ranking: the report's 200 seeds and paired differences are the stronger
one (``insbench report --ordering-seeds 200``).
The rest of this docstring was measured on MuJoCo 4.0.1. The NHC halves the 2drms over the
run (5.7 to 3.1 m).
With the paper's gyros the final error is the heading drift of their 1 % scale factor; with
it and the misalignment off the NHC still does not pay at the end (30 seeds: zupt 1.15,
zupt+nhc 1.61 m), and its heading ends -2.9 deg off on average (se 0.9; with the
accelerometer's scale factor off too: -1.4 deg, se 0.9, 20 seeds). ZUPT alone owes its
final error to the ZARU at the stops: it learns the gyro bias there, and through the bias's
correlation with the position the filter takes back the position drift that bias caused
(with the ZARU's position gain zeroed, ZUPT alone ends at 2.86 m on seeds 1-30). With the
NHC that correction does not pay (zeroed: zupt+nhc 2.03 -> 1.80 m). The accelerometer's
scale factor and misalignment cost zupt+nhc heading through the NHC: with them off in the
data, its final heading error is 6.6 deg rms instead of 8.1.
"""

import pytest

from bench import montecarlo as mc
from bench.scenario import load_scenario

SEEDS = list(range(1, 31))
AID_SETS = ["none", "zupt", "zupt+nhc", "zupt+nhc+odo"]
#: looser than the benchmark's 95 % band
BAND_P = 0.99
MIN_FRACTION = 0.9

#: one xdist worker runs the module, so its Monte Carlo fixture is computed once
pytestmark = pytest.mark.xdist_group("consistency")


@pytest.fixture(scope="module")
def monte_carlo():
    scenario = load_scenario("triangle-3-stops")
    # The first seed here: on a cold numba cache it compiles the filter's kernels once, which
    # the pool's workers then inherit, instead of each compiling them at once on the cores
    # that the rest of the suite shares (about a minute of a core each).
    results = mc.run_mc(scenario, SEEDS[:1], AID_SETS, nees=True, workers=1)
    results += mc.run_mc(scenario, SEEDS[1:], AID_SETS, nees=True, workers=2)
    return results, mc.summarise(results, p=BAND_P)


NOT_YET = pytest.mark.xfail(strict=True, reason="not yet consistent on the bench (docstring)")


@pytest.mark.parametrize(
    "block",
    [
        "position",
        "velocity",
        "attitude",
    ],
)
def test_nees_of_each_block_lies_in_the_chi_square_band(monte_carlo, block):
    _, summary = monte_carlo
    cons = summary["aids"]["zupt+nhc+odo"]["consistency"][block]
    assert cons["band_fraction"] >= MIN_FRACTION, cons


@pytest.mark.parametrize(
    "name",
    [
        "nis_velocity",
        "nis_zaru",
        pytest.param("nis_nhc", marks=NOT_YET),
        "nis_odometer",
    ],
)
def test_nis_of_each_measurement_type_lies_in_the_chi_square_band(monte_carlo, name):
    _, summary = monte_carlo
    cons = summary["aids"]["zupt+nhc+odo"]["consistency"][name]
    assert cons["band_fraction"] >= MIN_FRACTION, cons


def test_nees_stays_within_two_and_a_half_times_its_dof(monte_carlo):
    # A weaker, passing bound that guards against regressions. The means were 17, 48, 27
    # (position, velocity, attitude) before the consider parameters, 7.2, 13.3, 10.8
    # before the heading-frame reset, the channel delays and the wheel slips; 3.7, 4.8, 4.6
    # before the NHC spacing; 3.5, 4.7, 4.5 before the propagated heading mode, the bounce
    # per speed and the A/D rest offset; 2.65, 3.21, 2.71 before the lever-arm consider
    # columns; 2.67, 2.67, 2.67 before the odometer's scale column and slip; now 2.67,
    # 2.91, 2.71.
    _, summary = monte_carlo
    cons = summary["aids"]["zupt+nhc+odo"]["consistency"]
    for block in mc.BLOCKS:
        assert 0.3 < cons[block]["mean"] < 2.5 * 3, (block, cons[block])


def test_each_aid_lowers_the_median_final_error(monte_carlo):
    _, summary = monte_carlo
    err = [summary["aids"][a]["median_final_error_m"] for a in AID_SETS]
    table = dict(zip(AID_SETS, err, strict=True))
    assert all(a > b for a, b in zip(err, err[1:], strict=False)), table


def test_each_aid_lowers_the_median_2drms(monte_carlo):
    # Over the whole run each aid pays (seeds 1-30: none 2464, zupt 5.7, zupt+nhc 3.1,
    # zupt+nhc+odo 2.2 m), whatever the last stop's error says (docstring).
    _, summary = monte_carlo
    err = [summary["aids"][a]["median_twodrms_m"] for a in AID_SETS]
    table = dict(zip(AID_SETS, err, strict=True))
    assert all(a > b for a, b in zip(err, err[1:], strict=False)), table


def test_a_standing_car_with_zupt_stays_within_a_decimetre():
    results = mc.run_mc(load_scenario("static-60"), [1, 2], ["zupt"], workers=2)
    for r in results:
        assert r["aids"]["zupt"]["metrics"]["twodrms_m"] < 0.1, r["seed"]
