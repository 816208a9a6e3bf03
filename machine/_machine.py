"""The simulated machine (docs/machine.md): an X-Y table with a two-finger gripper, the Python
reference engine.

Three axes (channel 0 x: the wrist's carriage, 1 y: the table, 2 fingers: the opening
between the fingers' inner faces, the fingers symmetric about the wrist's x). Each axis
obeys m·ẍ = gain·sat(u) - b·ẋ + contact forces; between two ticks the linear part is
integrated exactly (zero-order hold on the force, the matrix exponential of the
augmented axis model computed once at construction), so a tick costs a 2x2 multiply on
plain floats per axis. End stops clamp. The object is pushed by one finger and gripped
by both; position sensors are quantised and optionally noisy; faults come from the
scenario. docs/machine.md describes the model, its parameters and its rules.

One tick, as the generated program drives it (docs/language.md §9.3):

    machine.read_position(ch), read_touch(ch), *_status(ch)   # sensors at t_k
    ... the program reacts and commits ...
    machine.write_actuator(ch, u)                              # held until rewritten
    machine.channels()                                         # trace row for t_k
    machine.step()                                             # t_k → t_k+1

Everything is deterministic for a given scenario: the sensor noise of channel ch at tick
k is a pure function of (seed, ch, k), whatever reads it and when.
"""

from __future__ import annotations

import math

from ._kinds import (
    ACTUATOR_DEAD,
    ACTUATOR_SATURATED,
    CHANNEL_NAMES,
    END_STOP,
    OBJECT_FAULTS,
    OK,
    SENSOR_DEAD,
    SENSOR_STUCK,
)
from ._scenario import Fault, Scenario

# Servo gains that give a stable, well-damped sampled loop on every axis of the default
# machine (tests/test_servo_gains.py; docs/machine.md, "Gains"): u = Kp·e + I,
# I := I + Ki·T·e, every T = 20 ms.
SERVO_KP = 80000.0  # N/m
SERVO_KI = 224000.0  # N/(m·s)
SERVO_T = 0.02  # s

TOUCH_EPS = 1e-9  # m: a face this close to the object touches it
V_EPS = 1e-9  # m/s: below this a gripped object's sliding friction acts as stiction
_NEVER = 1 << 62

_M64 = (1 << 64) - 1


def _splitmix64(z: int) -> int:
    z = (z + 0x9E3779B97F4A7C15) & _M64
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _M64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _M64
    return z ^ (z >> 31)


def gaussian(seed: int, channel: int, k: int) -> float:
    """Standard normal sample for (seed, channel, tick): splitmix64 hashing and
    Box-Muller, easy to reproduce bit for bit in C."""
    h1 = _splitmix64(_splitmix64(_splitmix64(seed) ^ channel) ^ k)
    h2 = _splitmix64(h1)
    u1 = ((h1 >> 11) + 1) * 2.0**-53  # (0, 1]
    u2 = (h2 >> 11) * 2.0**-53  # [0, 1)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


Discrete = tuple[float, float, float, float, float, float]


def discretise(mass: float, friction: float, dt: float) -> Discrete:
    """Exact zero-order-hold discretisation of m·ẍ = F - b·ẋ over dt.

    Returns (a11, a12, a21, a22, g1, g2) with
    x' = a11·x + a12·v + g1·F and v' = a21·x + a22·v + g2·F: the matrix exponential of
    the augmented matrix [[A, B], [0, 0]]·dt holds Φ = e^{A·dt} and Γ = ∫e^{A·s}ds·B.
    """
    # numpy/scipy only here, at construction: importing the module stays cheap.
    import numpy as np
    from scipy.linalg import expm

    aug = np.zeros((3, 3))
    aug[0, 1] = 1.0
    aug[1, 1] = -friction / mass
    aug[1, 2] = 1.0 / mass
    e = expm(aug * dt)
    return (
        float(e[0, 0]),
        float(e[0, 1]),
        float(e[1, 0]),
        float(e[1, 1]),
        float(e[0, 2]),
        float(e[1, 2]),
    )


class Machine:
    """The simulated X-Y table with gripper, stepped tick by tick (see the module doc)."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        mp = scenario.machine
        axes = mp.axes
        self.tick: float = scenario.tick
        self.k: int = 0
        # Axis state and parameters, one list entry per channel.
        self._x = [a.initial for a in axes]
        self._v = [0.0, 0.0, 0.0]
        self._u = [0.0, 0.0, 0.0]  # commands as written (held)
        self._f = [0.0, 0.0, 0.0]  # drive forces from the held commands
        self._ext = [0.0, 0.0, 0.0]  # contact forces on the axes for the next step
        self._lo = [a.stop_low for a in axes]
        self._hi = [a.stop_high for a in axes]
        self._mass = [a.mass for a in axes]
        self._gain = [a.gain for a in axes]
        self._egain = list(self._gain)  # 0 once the drive is dead or tripped
        self._umax = [a.u_max for a in axes]
        self._stop_fault = [a.stop_fault for a in axes]
        self._stop = [0, 0, 0]  # 1 while pressed into an end stop
        self._free = [discretise(a.mass, a.friction, self.tick) for a in axes]
        self._mats = list(self._free)
        self._flat = tuple(c for m in self._free for c in m)
        self._limits = (*self._lo, *self._hi)
        self._general = False  # contact forces or a gripped object: the general step
        # Sensors and drives.
        # Readings are whole counts of the quantum: n / (counts per metre), so that a
        # decimal quantum gives the nearest double of the decimal reading.
        q = mp.quantum
        cpm = 1.0 / q if q else 0.0
        self._cpm = float(round(cpm)) if q and abs(cpm - round(cpm)) < 1e-6 * cpm else cpm
        self._noise = mp.noise
        self._seed = scenario.seed
        self._touch_ch = mp.touch_channel
        self._smode = [0, 0, 0]  # 0 ok, 1 dead, 2 stuck
        self._sval = [0.0, 0.0, 0.0]  # the stuck reading
        self._sstatus = [OK, OK, OK]
        self._astatus = [OK, OK, OK]  # ACTUATOR_DEAD / ACTUATOR_SATURATED (latched)
        self._stuck_watch: list[int] = []
        self._stuck_threshold = mp.stuck_threshold
        self._sat_since = [-1, -1, -1]  # tick the command went beyond u_max, or -1
        self._trip_ticks = max(1, round(mp.overload_time / self.tick))
        self._trip_tick = _NEVER
        # The object.
        obj = scenario.object
        self._present = obj is not None
        self._ox = obj.x if obj else 0.0
        self._oy = obj.y if obj else 0.0
        self._ow = obj.width if obj else 0.0
        self._om = obj.mass if obj else 0.0
        self._mu = obj.mu if obj else 0.0
        self._gmu = obj.grip_mu if obj else 0.0  # pad-object friction coefficient
        self._g = mp.gravity
        self._fric = self._mu * self._om * self._g
        self._band = 0.5 * (mp.finger_depth + (obj.depth if obj else 0.0))
        self._thick = mp.finger_thickness
        self._pad = mp.pad
        self._gripped = False
        self._slip = False  # gripped, but sliding along the pads in y
        self._voy = 0.0  # the object's y velocity while it slips
        self._pdir = 0.0  # direction of the pads' sliding friction on it: +1 or -1
        self._ever_gripped = False
        self._engaged = False  # in the fingers' y-band, between the inner faces
        self._gdx = 0.0  # offset of a gripped object from the wrist
        self._gdy = 0.0
        self._ref = (self._ox, self._oy)  # where pushes are measured from
        self._max_push = 0.0
        self._collision = False
        self._touch = (False, False)
        self._contact = [0.0, 0.0]
        masses = {self._om} | {
            f.value for f in scenario.faults if f.kind == "heavier_load" and f.value
        }
        self._grip_mats = {
            m: [discretise(axes[i].mass + m, axes[i].friction, self.tick) for i in (0, 1)]
            for m in masses
            if obj
        }
        # Faults, in time order, each from the first tick at or after its time.
        order = sorted(enumerate(scenario.faults), key=lambda p: (p[1].at, p[0]))
        self._faults = [(math.ceil(f.at / self.tick - 1e-9), f) for _, f in order]
        self._fi = 0
        self._next_fault = self._faults[0][0] if self._faults else _NEVER
        self._next_event = _NEVER
        if self._next_fault <= 0:
            self._apply_faults()
        self._resolve_object()
        self._schedule()

    # ------------------------------------------------------------------ sensors, drives

    def read_position(self, ch: int) -> float:
        """The position sensor of channel ch at t_k: quantised, noisy, or as a fault
        makes it (a dead sensor reads 0.0, a stuck one its frozen value)."""
        mode = self._smode[ch]
        if mode:
            return 0.0 if mode == 1 else self._sval[ch]
        x = self._x[ch]
        if self._noise:
            x += self._noise * gaussian(self._seed, ch, self.k)
        c = self._cpm
        if c:
            x = math.floor(x * c + 0.5) / c
        return x

    def position_status(self, ch: int) -> int:
        """OK, SENSOR_DEAD or SENSOR_STUCK (once the axis moved stuck_threshold away
        from the frozen reading)."""
        return self._sstatus[ch]

    def read_touch(self, ch: int) -> tuple[bool, bool]:
        """The touch sensors (left, right) on the fingers' inner faces; left is the finger
        at the lower x."""
        if ch != self._touch_ch:
            raise ValueError(f"no touch sensor on channel {ch} (it is on {self._touch_ch})")
        return self._touch

    def write_actuator(self, ch: int, u: float) -> None:
        """Set the command of channel ch; it is held (zero-order hold) until rewritten.
        The force is gain·u saturated at ±u_max; a command held beyond u_max for
        overload_time trips the drive (ACTUATOR_SATURATED)."""
        if u != u:
            raise ValueError(f"actuator command on channel {ch} is NaN")
        self._u[ch] = u
        lim = self._umax[ch]
        if u > lim:
            u = lim
        elif u < -lim:
            u = -lim
        else:
            self._f[ch] = self._egain[ch] * u
            if self._sat_since[ch] >= 0:
                self._sat_since[ch] = -1
                self._update_trip()
            return
        self._f[ch] = self._egain[ch] * u
        if self._sat_since[ch] < 0 and self._egain[ch]:
            self._sat_since[ch] = self.k
            self._update_trip()

    def actuator_status(self, ch: int) -> int:
        """ACTUATOR_DEAD, ACTUATOR_SATURATED (tripped), END_STOP (the axis pressed into an
        end stop during the last step) or OK."""
        s = self._astatus[ch]
        if s:
            return s
        return END_STOP if self._stop[ch] and self._stop_fault[ch] else OK

    # ---------------------------------------------------------------------------- step

    def step(self) -> None:
        """Advance from t_k to t_k+1 with the held commands."""
        if self._general:
            self._step_general()
        else:
            # The common case, written out for speed: no contact force, nothing gripped,
            # the free axes' matrices.
            (a11, a12, a21, a22, g1, g2, b11, b12, b21, b22, h1, h2,
             c11, c12, c21, c22, k1, k2) = self._flat  # fmt: skip
            x = self._x
            v = self._v
            x0, x1, x2 = x
            v0, v1, v2 = v
            f0, f1, f2 = self._f
            lo0, lo1, lo2, hi0, hi1, hi2 = self._limits
            stop = self._stop
            y = a11 * x0 + a12 * v0 + g1 * f0
            w = a21 * x0 + a22 * v0 + g2 * f0
            if lo0 <= y <= hi0:
                stop[0] = 0
            else:
                y, w, stop[0] = (hi0 if y > hi0 else lo0), 0.0, 1
            x[0] = y
            v[0] = w
            y = b11 * x1 + b12 * v1 + h1 * f1
            w = b21 * x1 + b22 * v1 + h2 * f1
            if lo1 <= y <= hi1:
                stop[1] = 0
            else:
                y, w, stop[1] = (hi1 if y > hi1 else lo1), 0.0, 1
            x[1] = y
            v[1] = w
            if self._present and (self._engaged or abs(y - self._oy) < self._band):
                y2 = c11 * x2 + c12 * v2 + k1 * f2
                w = c21 * x2 + c22 * v2 + k2 * f2
                if lo2 <= y2 <= hi2:
                    stop[2] = 0
                else:
                    y2, w, stop[2] = (hi2 if y2 > hi2 else lo2), 0.0, 1
                x[2] = y2
                v[2] = w
                self._resolve_object()
            else:
                y = c11 * x2 + c12 * v2 + k1 * f2
                w = c21 * x2 + c22 * v2 + k2 * f2
                if lo2 <= y <= hi2:
                    stop[2] = 0
                else:
                    y, w, stop[2] = (hi2 if y > hi2 else lo2), 0.0, 1
                x[2] = y
                v[2] = w
        self.k += 1
        if self.k >= self._next_event:
            self._events()

    def _step_general(self) -> None:
        """A step with contact forces or a gripped object (dragged with sliding
        friction, the x and y axes carrying its mass)."""
        x = self._x
        v = self._v
        f = self._f
        ext = self._ext
        c11, c12, c21, c22, k1, k2 = self._mats[2]
        _lo0, _lo1, lo2, _hi0, _hi1, hi2 = self._limits
        stop = self._stop
        x2 = x[2]
        v2 = v[2]
        f0 = f[0] + ext[0]
        f1 = f[1] + ext[1]
        f2 = f[2] + ext[2]
        if self._gripped:
            if self._slip:
                self._step_slip(f0, f1)
            else:
                self._step_stick(f0, f1)
        else:
            self._step_xy(f0, f1)
        y = c11 * x2 + c12 * v2 + k1 * f2
        w = c21 * x2 + c22 * v2 + k2 * f2
        if lo2 <= y <= hi2:
            stop[2] = 0
        else:
            y, w, stop[2] = (hi2 if y > hi2 else lo2), 0.0, 1
        x[2] = y
        v[2] = w
        self._resolve_object()

    def _step_xy(self, f0: float, f1: float) -> None:
        """The x and y axes over one tick with the forces f0, f1 (no object held)."""
        x = self._x
        v = self._v
        stop = self._stop
        (a11, a12, a21, a22, g1, g2), (b11, b12, b21, b22, h1, h2) = self._mats[:2]
        lo0, lo1, _lo2, hi0, hi1, _hi2 = self._limits
        x0, x1 = x[0], x[1]
        v0, v1 = v[0], v[1]
        y = a11 * x0 + a12 * v0 + g1 * f0
        w = a21 * x0 + a22 * v0 + g2 * f0
        if lo0 <= y <= hi0:
            stop[0] = 0
        else:
            y, w, stop[0] = (hi0 if y > hi0 else lo0), 0.0, 1
        x[0] = y
        v[0] = w
        y = b11 * x1 + b12 * v1 + h1 * f1
        w = b21 * x1 + b22 * v1 + h2 * f1
        if lo1 <= y <= hi1:
            stop[1] = 0
        else:
            y, w, stop[1] = (hi1 if y > hi1 else lo1), 0.0, 1
        x[1] = y
        v[1] = w

    def _capacity(self) -> float:
        """What the pads can hold in y at t_k: 2·grip_mu·N (docs/machine.md §2)."""
        return 2.0 * self._gmu * self._grip_force()

    def _grip_force(self) -> float:
        """The normal force N of each pad on the object: the fingers' closing drive force
        while both rigid faces are on a gripped object, else 0 (the pads exert none)."""
        f2 = self._f[2]
        if self._gripped and f2 < 0.0 and self._contact[0] and self._contact[1]:
            return -f2
        return 0.0

    def _step_stick(self, f0: float, f1: float) -> None:
        """A step with the object held: the x and y axes carry its mass and drag it over
        the surface against its sliding friction. The object starts to slip (from the
        next step on) when the y force its motion needed exceeds what the pads hold."""
        v = self._v
        stop = self._stop
        v0, v1 = v[0], v[1]
        cap = self._capacity()
        held = False
        dx = dy = 0.0
        fr = self._fric
        if fr:
            # Sliding friction of the dragged object, held constant over the tick in the
            # direction of motion at t_k (or of the drive force, starting from rest).
            s = math.hypot(v0, v1)
            if s > V_EPS:
                dx = v0 / s
                dy = v1 / s
            else:
                fd = math.hypot(f0, f1)
                if fd <= fr:
                    held = True  # static friction holds the axes
                else:
                    dx = f0 / fd
                    dy = f1 / fd
            f0 -= fr * dx
            f1 -= fr * dy
        if held:
            v[0] = v[1] = 0.0
            stop[0] = stop[1] = 0
            return  # at rest: the pads need to give nothing
        self._step_xy(f0, f1)
        if (dx or dy) and v[0] * dx + v[1] * dy < 0.0:
            v[0] = v[1] = 0.0  # friction stopped it within the tick: it sticks
        # The y force on the object over the tick: its inertia plus its sliding friction.
        need = self._om * (v[1] - v1) / self.tick + fr * dy
        if need > cap or -need > cap:
            self._slip = True
            self._voy = v[1]
            self._pdir = 1.0 if need > 0.0 else -1.0
            self._mats[1] = self._free[1]

    def _step_slip(self, f0: float, f1: float) -> None:
        """A step with the object slipping along the pads: boxed between the rigid faces
        it moves with the wrist in x (the x axis carries its mass); in y the pads drag it
        with their sliding friction cap = 2·grip_mu·N, against its own sliding friction
        over the surface, and the y axis feels the reaction. It sticks again once the
        relative sliding stops."""
        x = self._x
        v = self._v
        v0, v1 = v[0], v[1]
        m = self._om
        cap = self._capacity()
        voy = self._voy
        rel = v1 - voy
        if rel > 0.0:
            self._pdir = 1.0
        elif rel < 0.0:
            self._pdir = -1.0
        pdir = self._pdir
        fr = self._fric
        dx = dy = 0.0
        s = math.hypot(v0, voy)
        if s > V_EPS:
            dx = v0 / s
            dy = voy / s
        # The pads' force on the object: what would bring it to the fingers' speed within
        # the tick (against its own friction), no more than their sliding friction cap.
        p = m * rel / self.tick + fr * dy
        if p > cap:
            p = cap
        elif p < -cap:
            p = -cap
        self._step_xy(f0 - fr * dx, f1 - p)
        tick = self.tick
        if s > V_EPS:
            wy = voy + tick * (p - fr * dy) / m
            if wy * voy < 0.0:
                wy = 0.0  # friction stopped it within the tick
        elif p > fr:
            wy = tick * (p - fr) / m
        elif -p > fr:
            wy = tick * (p + fr) / m
        else:
            wy = 0.0  # static friction holds it
        self._oy += 0.5 * tick * (voy + wy)
        self._voy = wy
        if (v[1] - wy) * pdir <= V_EPS:
            # The sliding stopped: the object sticks again (momentum kept).
            my = self._mass[1]
            v[1] = (my * v[1] + m * wy) / (my + m)
            self._slip = False
            self._mats[1] = self._grip_mats[m][1]
            self._gdy = self._oy - x[1]

    @property
    def t(self) -> float:
        """Time t_k = k·tick, s."""
        return self.k * self.tick

    def _events(self) -> None:
        """Whatever is due at the new tick: a drive trip, faults, stuck-sensor checks."""
        if self.k >= self._trip_tick:
            self._trip()
        if self.k >= self._next_fault:
            self._apply_faults()
        x = self._x
        for ch in self._stuck_watch:
            if abs(x[ch] - self._sval[ch]) > self._stuck_threshold:
                self._sstatus[ch] = SENSOR_STUCK
        self._schedule()

    def _schedule(self) -> None:
        nxt = min(self._trip_tick, self._next_fault)
        if self._stuck_watch:
            nxt = min(nxt, self.k + 1)
        self._next_event = nxt

    # ------------------------------------------------------------------------- contact

    def _resolve_object(self) -> None:
        """Contact of the fingers with the object at the new positions: grip, push or
        nothing; sets the touch sensors, the contact flags and the contact forces for
        the next step."""
        ext = self._ext
        contact = self._contact
        if self._general:
            ext[0] = ext[1] = ext[2] = 0.0
        if not self._present:
            contact[0] = contact[1] = 0.0
            self._touch = (False, False)
            self._general = False
            return
        x = self._x
        xw = x[0]
        o = x[2]
        w = self._ow
        pad = self._pad
        if self._gripped:
            # The object moves with the wrist; the fingers close on it down to its width
            # (the pads compress) and a rigid face shifts it within the grip.
            if o <= w:
                x[2] = w
                if self._v[2] < 0.0:
                    self._v[2] = 0.0
                self._stop[2] = 0
                off = h = 0.0
            else:
                h = 0.5 * (o - w)
                off = self._gdx
                if off > h:
                    off = h
                elif off < -h:
                    off = -h
            gl = off + h
            gr = h - off
            slip = self._slip
            if gl <= pad and gr <= pad and (not slip or abs(x[1] - self._oy) < self._band):
                self._gdx = off
                self._ox = xw + off
                if not slip:
                    self._oy = x[1] + self._gdy
                contact[0] = 1.0 if gl <= TOUCH_EPS else 0.0
                contact[1] = 1.0 if gr <= TOUCH_EPS else 0.0
                return  # touch stays (True, True); still the general step
            # The fingers opened (a pad left the object) or the object slipped out of
            # their y-band: it stays where it is (its momentum is neglected).
            self._gripped = False
            self._slip = False
            self._mats = list(self._free)
            self._ox = xw + off
            if not slip:
                self._oy = x[1] + self._gdy
        self._general = False
        ox = self._ox
        if abs(x[1] - self._oy) >= self._band:
            self._engaged = False
            contact[0] = contact[1] = 0.0
            self._touch = (False, False)
            return
        hw = 0.5 * w
        xl = xw - 0.5 * o
        xr = xw + 0.5 * o
        if not self._engaged:
            if xl <= ox - hw + TOUCH_EPS and ox + hw <= xr + TOUCH_EPS:
                self._engaged = True
            else:
                th = self._thick
                ol = ox - hw
                orr = ox + hw
                if (ol < xl and orr > xl - th) or (ol < xr + th and orr > xr):
                    self._collision = True
                contact[0] = contact[1] = 0.0
                self._touch = (False, False)
                return
        v = self._v
        closing = v[2] < 0.0
        if o <= w:
            # Both rigid faces on the object: the fingers stop at its width, centred.
            x[2] = w
            if closing:
                v[2] = 0.0
            self._stop[2] = 0
            self._ox = xw
            self._note_push()
            gl = gr = 0.0
        else:
            gl = (ox - hw) - xl
            gr = xr - (ox + hw)
            if gl < 0.0:  # the left rigid face pushes the object toward +x
                self._ox = ox - gl
                gr += gl
                gl = 0.0
                fr = self._fric
                if fr:
                    ext[0] = -fr
                    ext[2] = 0.5 * fr
                    self._general = True
                self._note_push()
            elif gr < 0.0:  # the right one pushes it toward -x
                self._ox = ox + gr
                gl += gr
                gr = 0.0
                fr = self._fric
                if fr:
                    ext[0] = fr
                    ext[2] = 0.5 * fr
                    self._general = True
                self._note_push()
        contact[0] = 1.0 if gl <= TOUCH_EPS else 0.0
        contact[1] = 1.0 if gr <= TOUCH_EPS else 0.0
        left = gl <= pad + TOUCH_EPS
        right = gr <= pad + TOUCH_EPS
        self._touch = (left, right)
        if left and right and closing:
            self._grip()

    def _grip(self) -> None:
        """Both pads on the object while the fingers close: it is held from now on."""
        x = self._x
        v = self._v
        self._gripped = True
        self._slip = False
        self._ever_gripped = True
        self._gdx = self._ox - x[0]
        self._gdy = self._oy - x[1]
        m = self._om
        for i in (0, 1):  # the object, at rest, joins the moving axes (momentum kept)
            v[i] *= self._mass[i] / (self._mass[i] + m)
        self._mats = [*self._grip_mats[m], self._free[2]]
        self._ext[0] = self._ext[1] = self._ext[2] = 0.0
        self._general = True
        self._touch = (True, True)

    def _note_push(self) -> None:
        if not self._ever_gripped:
            d = math.hypot(self._ox - self._ref[0], self._oy - self._ref[1])
            if d > self._max_push:
                self._max_push = d

    # -------------------------------------------------------------------------- faults

    def _update_trip(self) -> None:
        since = [s for s in self._sat_since if s >= 0]
        self._trip_tick = min(since) + self._trip_ticks if since else _NEVER
        self._schedule()

    def _trip(self) -> None:
        for ch, since in enumerate(self._sat_since):
            if since >= 0 and self.k - since >= self._trip_ticks:
                self._disable(ch, ACTUATOR_SATURATED)
        self._update_trip()

    def _disable(self, ch: int, status: int) -> None:
        self._astatus[ch] = status
        self._egain[ch] = 0.0
        self._f[ch] = 0.0
        self._sat_since[ch] = -1

    def _apply_faults(self) -> None:
        touched_object = False
        while self._fi < len(self._faults) and self._faults[self._fi][0] <= self.k:
            fault = self._faults[self._fi][1]
            self._apply(fault)
            touched_object = touched_object or fault.kind in OBJECT_FAULTS
            self._fi += 1
        self._next_fault = self._faults[self._fi][0] if self._fi < len(self._faults) else _NEVER
        if touched_object:
            self._resolve_object()
        self._update_trip()

    def _apply(self, fault: Fault) -> None:
        kind = fault.kind
        ch = fault.channel
        if kind == "sensor_dead":
            assert ch is not None
            self._smode[ch] = 1
            self._sstatus[ch] = SENSOR_DEAD
        elif kind == "sensor_stuck":
            assert ch is not None
            value = fault.value if fault.value is not None else self.read_position(ch)
            self._smode[ch] = 2
            self._sval[ch] = value
            if ch not in self._stuck_watch:
                self._stuck_watch.append(ch)
        elif kind == "actuator_dead":
            assert ch is not None
            self._disable(ch, ACTUATOR_DEAD)
        elif kind == "actuator_saturated":
            assert ch is not None
            lim = fault.value if fault.value is not None else 0.1 * self._umax[ch]
            self._umax[ch] = lim
            self.write_actuator(ch, self._u[ch])  # the held command, under the new limit
        elif kind == "object_missing":
            self._present = False
            self._release()
            self._engaged = False
        elif kind == "object_displaced":
            if not self._present:
                return
            assert fault.value is not None
            self._release()  # knocked out of the fingers, if it was held
            if ch == 1:
                self._oy += fault.value
            else:
                self._ox += fault.value
            self._ref = (self._ox, self._oy)  # a displacement is not a push
            self._engaged = False
        elif kind == "heavier_load":
            assert fault.value is not None
            self._om = fault.value
            self._fric = self._mu * self._om * self._g
            if self._gripped:
                self._mats = [*self._grip_mats[self._om], self._free[2]]
                if self._slip:
                    self._mats[1] = self._free[1]

    def _release(self) -> None:
        if self._gripped:
            self._gripped = False
            self._slip = False
            self._mats = list(self._free)

    # --------------------------------------------------------------------------- trace

    @staticmethod
    def channel_names() -> list[str]:
        """Names of the trace channels, in the order of `channel_values`."""
        return list(CHANNEL_NAMES)

    def channel_values(self) -> list[float]:
        """The plant's values at t_k, in the order of `channel_names` (floats; booleans
        as 0.0/1.0; the object's pose NaN when there is none)."""
        x0, x1, x2 = self._x
        v0, v1, v2 = self._v
        u0, u1, u2 = self._u
        f0, f1, f2 = self._f
        s0, s1, s2 = self._sstatus
        a0, a1, a2 = self._astatus
        p0, p1, p2 = self._stop
        e0, e1, e2 = self._stop_fault
        left, right = self._touch
        if self._present:
            obj = (1.0, self._ox, self._oy, 1.0 if self._gripped else 0.0)
        else:
            obj = (0.0, math.nan, math.nan, 0.0)
        c = self._cpm
        if self._noise or self._smode != [0, 0, 0]:
            read = self.read_position
            m0, m1, m2 = read(0), read(1), read(2)
        elif c:
            fl = math.floor
            m0, m1, m2 = fl(x0 * c + 0.5) / c, fl(x1 * c + 0.5) / c, fl(x2 * c + 0.5) / c
        else:
            m0, m1, m2 = x0, x1, x2
        return [
            x0, v0, float(u0), f0, m0, float(s0),
            float(a0 or (END_STOP if p0 and e0 else OK)),
            x1, v1, float(u1), f1, m1, float(s1),
            float(a1 or (END_STOP if p1 and e1 else OK)),
            x2, v2, float(u2), f2, m2, float(s2),
            float(a2 or (END_STOP if p2 and e2 else OK)),
            float(p0), float(p1), float(p2),
            *obj,
            1.0 if left else 0.0,
            1.0 if right else 0.0,
            self._contact[0],
            self._contact[1],
            1.0 if self._collision else 0.0,
            self._grip_force(),
            1.0 if self._slip else 0.0,
        ]  # fmt: skip

    def channels(self) -> dict[str, float]:
        """The plant's values at t_k by channel name (see `channel_names`)."""
        return dict(zip(CHANNEL_NAMES, self.channel_values(), strict=True))

    # ----------------------------------------------------------------------- accessors

    def object_pose(self) -> tuple[float, float] | None:
        """Centre (x, y) of the object, m, or None when there is none."""
        return (self._ox, self._oy) if self._present else None

    def fingers_opening(self) -> float:
        """Distance between the fingers' inner faces, m."""
        return self._x[2]

    def true_position(self, ch: int) -> float:
        """Position of axis ch, m, as the physics has it (not as the sensor reads it)."""
        return self._x[ch]

    def velocity(self, ch: int) -> float:
        return self._v[ch]

    @property
    def gripped(self) -> bool:
        return self._gripped

    @property
    def max_push(self) -> float:
        """Largest displacement of the object (m) by the fingers before it was first
        gripped (the centring squeeze at the grip included; fault displacements not)."""
        return self._max_push
