"""Turning while pronking (issue 15; nabi_control's README, "Turning while pronking"). No ROS.

The hip yaw joints move the feet sideways in opposite senses; `HopTurning` is the part of
`HopState` that plans that sweep at liftoff, follows it in flight and on the ground, and adapts
its gain at touchdown (HopConfig, "Turning"); `ground_sweep` and `limit_turn` are its pure steps.
"""
from __future__ import annotations

import math

from nabi_control.core.states.base import _clamp
from nabi_control.core.virtual_robot import N_LEGS

# the hip yaw joints' reach the turning and the flight's roll levelling share (the joints'
# range is +-0.5 rad in nabi2.xml; a margin keeps the lateral spring off the limit stops)
TURN_HIP_YAW_LIMIT_RAD = 0.45
HOP_PERIOD_GUESS_S = 0.5   # a hop's period before the first one is measured
HOP_FLIGHT_GUESS_S = 0.25  # ... and its flight's
TURN_ROOM_RATE_M_S = 0.5   # how fast the turning's feet give way to the roll levelling


def ground_sweep(t_s: float, d0_m: float, r0_m_s: float, r1_m_s: float,
                 ramp_s: float) -> tuple[float, float]:
    """A turning ground phase's offset delta and rate t_s after touchdown (HopState;
    nabi_control's README, "Turning while pronking"): from the landing's offset d0 and rate r0
    to the planned rate r1 over ramp_s (constant acceleration), then on at r1. A ground phase
    longer than the one its stroke was planned for (the thrust waiting for the rocking to
    settle) sweeps on past the planned stroke, within the hip yaw's room (HopState._set_turn:
    its joint limit). An end at max_turn_dy_m was tried (session 26), the feet held there or
    braked to it over ramp_s: with the commands 3 periods late the core loop then fell in 2 of
    the 2 runs (seeds 1 and 4 at -0.5 rad/s) that the sweep going on keeps up, the body's yaw
    stopped in the stance that waits for the rocking."""
    if t_s < ramp_s:
        return (d0_m + r0_m_s * t_s + 0.5 * (r1_m_s - r0_m_s) * t_s * t_s / ramp_s,
                r0_m_s + (r1_m_s - r0_m_s) * t_s / ramp_s)
    return d0_m + 0.5 * (r0_m_s + r1_m_s) * ramp_s + r1_m_s * (t_s - ramp_s), r1_m_s


def limit_turn(current_m: float, delta_m: float, rate_m_s: float, room_m: float,
               dt_s: float) -> tuple[float, float, bool]:
    """This tick's turning offset and rate from the plan's (delta, rate) and the offset set last
    tick (current), within the room the hip yaw joints leave the turning (|offset| <= room),
    and whether the plan was cut. The room moves with the flight's roll levelling, which reads
    the roll rate: where it cuts the plan, a step in it is not passed on as a step of the feet,
    which approach the room's edge at TURN_ROOM_RATE_M_S. Where the plan is within the room it
    is taken as it is, also just after a cut: returning to the plan at that rate instead (tried,
    session 26) left the feet behind the sweep they turn the body with, and with the commands 3
    periods late the core loop fell in 3 of 3 runs that the step back keeps up (seeds 3-5)."""
    if abs(delta_m) > room_m:
        target = _clamp(delta_m, room_m)
        return current_m + _clamp(target - current_m, TURN_ROOM_RATE_M_S * dt_s), 0.0, True
    return delta_m, rate_m_s, False



class HopTurning:
    """The turning of `HopState` (which holds the state these methods read and set; see its
    ``__init__``): the plan at liftoff, the flight's and the ground phase's offsets, the gain's
    adaptation at touchdown."""

    def _hop_turned(self, ctx) -> None:
        """At touchdown: the hop that ends here (touchdown to touchdown) turned the body by
        yaw_hop over t_hop; the gain from the planned yaw rate to the ground phase's adapts to
        the shortfall (HopConfig, k_turn_gain), while a yaw rate is planned."""
        hop = self.params
        if self.wz_td is not None:
            self.t_hop = min(2.0, max(0.1, ctx.now_s - self.t_td))
            self.hop_yaw_rate = self.yaw_hop / self.t_hop
            if ctx.config.turns(self.gait) and not self.stopping and abs(self.wz_td) >= hop.min_adapt_yaw_rate_rad_s:
                gain = self.turn_gain + hop.k_turn_gain * (self.wz_td - self.hop_yaw_rate) / self.wz_td
                # (it grows on a hop whose stroke was cut to max_turn_dy_m too, up to
                # max_turn_gain: holding it there was tried, session 26, and the core loop's
                # turning sequence, seed 3, fell in the right turn that this one holds)
                self.turn_gain = min(hop.max_turn_gain, max(1.0, gain))
        self.wz_td = self.wz_plan
        self.yaw_hop = 0.0

    def _plan_turn(self, robot, ctx) -> None:
        """At liftoff: the coming ground phase's sweep rate and the flight that leads to it.

        The planned yaw rate omega_p follows cmd_vel.angular.z within max_yaw_accel_rad_s2 (zero
        when stopping or when the gait does not turn); the ground phase turns the body at
        omega_s = g omega_p (g the adapted gain: the flight's reaction gives some of it back), so
        its planted feet sweep at ``delta_dot = -omega_s L / 2`` (L the feet's distance apart)
        for the ground phase's time T_g (the last one's), a stroke ``S = omega_s L T_g / 2``
        (within max_turn_dy_m either side): the flight lands them turn_landing_share of S out
        (near the leg planes: unequal front and back impacts with the feet apart sideways roll
        the body), and the sweep lifts them off the rest of S out the other side. The flight
        goes there from where the ground phase left the feet by a cubic
        (Hermite) curve over the last flight's time, starting and ending at the rate the
        ground phase left with: by the angular momentum the flight keeps, the body turns at the
        same rate at the landing as at the liftoff once the legs move as they did then, so the
        feet land with no yaw slip against the ground. Landing for a stop (stand, sit) is square
        and still."""
        hop = self.params
        self.t_ground = min(1.0, max(0.02, ctx.now_s - self.t_td))
        turning = ctx.config.turns(self.gait) and not self.stopping
        cmd = ctx.cmd_wz_rad_s if turning else 0.0
        self.wz_plan += _clamp(cmd - self.wz_plan, hop.max_yaw_accel_rad_s2 * self.t_hop)
        spread = robot.p_H_list[0][0] - robot.p_H_list[1][0]   # L, the feet's distance apart
        rate = -0.5 * spread * self.turn_gain * self.wz_plan
        # the stroke within max_turn_dy_m on either side of the leg planes
        share = hop.turn_landing_share
        stroke = min(abs(rate) * self.t_ground, hop.max_turn_dy_m / max(share, 1.0 - share))
        rate = math.copysign(stroke / self.t_ground, rate)
        land = -math.copysign(share * stroke, rate)
        r_land = self.turn_delta_rate
        if not turning:
            rate, land, r_land = 0.0, 0.0, 0.0
        self.turn_rate_ground = rate
        self.turn_flight = (self.turn_delta, self.turn_delta_rate, land, r_land, self.t_flight)
        self.turn_flight_t0 = 0.0

    def _land_for_stop(self, t: float) -> None:
        """A stop (stand, sit) asked for in flight: the rest of the flight goes from where the
        feet are now to square and still (the standing stance's feet are in the leg planes), over
        what is left of the planned flight time (at least stop_return_min_s)."""
        d0, r0, d1, r1, duration = self.turn_flight
        if d1 == 0.0 and r1 == 0.0:
            return
        left = max(self.params.stop_return_min_s, self.turn_flight_t0 + duration - t)
        self.turn_flight = (self.turn_delta, self.turn_delta_rate, 0.0, 0.0, left)
        self.turn_flight_t0 = t
        self.turn_rate_ground = 0.0

    def _flight_turn(self, t: float) -> tuple[float, float]:
        """The flight's offset and rate t s after liftoff (the plan of _plan_turn; past the
        planned time, on at the landing rate)."""
        d0, r0, d1, r1, duration = self.turn_flight
        t -= self.turn_flight_t0
        if t >= duration:
            return d1 + r1 * (t - duration), r1
        s = t / duration
        s2, s3 = s * s, s * s * s
        delta = (2.0 * s3 - 3.0 * s2 + 1.0) * d0 + (s3 - 2.0 * s2 + s) * duration * r0 \
            + (3.0 * s2 - 2.0 * s3) * d1 + (s3 - s2) * duration * r1
        rate = (6.0 * s2 - 6.0 * s) * (d0 - d1) / duration + (3.0 * s2 - 4.0 * s + 1.0) * r0 \
            + (3.0 * s2 - 2.0 * s) * r1
        return delta, rate

    def _ground_turn(self, t: float) -> tuple[float, float]:
        """The ground phase's offset and rate t s after touchdown (ground_sweep)."""
        d0, r0 = self.turn_td
        return ground_sweep(t - self.turn_td_t, d0, r0, self.turn_rate_ground, self.params.turn_ramp_s)

    def _set_turn(self, delta: float, rate: float, room: float, dt_s: float) -> None:
        """This tick's offset and rate: the plan's within the hip yaw's room (limit_turn)."""
        self.turn_delta, self.turn_delta_rate, _ = limit_turn(self.turn_delta, delta, rate, room, dt_s)

    def _turn_room(self, robot, dy_common: float) -> float:
        """How far each foot may move sideways to turn, given the common sideways offset (the
        roll levelling's, which has priority): within the hip yaw's reach d sin(limit)."""
        d = min(abs(robot.p_B_list[i][0] - robot.hip_B[i][0]) for i in range(N_LEGS))
        return max(0.0, d * math.sin(TURN_HIP_YAW_LIMIT_RAD) - abs(dy_common))
