"""Body-segment parameters of the right arm: de Leva (1996) scaled to an individual."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from threecc.checks import positive

SEXES = ("male", "female")

# de Leva (1996), J Biomech 29(9):1223-1230, doi:10.1016/0021-9290(95)00178-6, Table 4, as
# collected in ../shared/REFERENCES.md §3. Mass: fraction of body mass. Centre of mass:
# fraction of the segment length from the proximal joint. Radii of gyration: fraction of the
# segment length about the sagittal (anteroposterior), transverse (mediolateral) and
# longitudinal axes through the centre of mass. The hand is measured to the fingertip.
DE_LEVA = {
    "male": {
        "upper_arm": {"mass": 0.0271, "com": 0.5772, "radii": (0.285, 0.269, 0.158)},
        "lower_arm": {"mass": 0.0162, "com": 0.4574, "radii": (0.276, 0.265, 0.121)},
        "hand": {"mass": 0.0061, "com": 0.3624, "radii": (0.288, 0.235, 0.184)},
    },
    "female": {
        "upper_arm": {"mass": 0.0255, "com": 0.5754, "radii": (0.278, 0.260, 0.148)},
        "lower_arm": {"mass": 0.0138, "com": 0.4559, "radii": (0.261, 0.257, 0.094)},
        "hand": {"mass": 0.0056, "com": 0.3427, "radii": (0.244, 0.208, 0.154)},
    },
}

# The thesis's average person and agent distribution (thesis §4.2, Table 4.2; REFERENCES.md §3).
#: The thesis's segment lengths, m (every agent has them): upper arm, lower arm, hand.
THESIS_LENGTHS = {"upper_arm": 0.2906, "lower_arm": 0.2944, "hand": 0.21}
#: The thesis's body mass per sex, kg: ``(mean, standard deviation)`` of its agent distribution.
THESIS_BODY_MASS = {"male": (80.0, 1.0), "female": (65.0, 1.0)}
#: The thesis's shoulder MVT per sex, N·m: ``(mean, standard deviation)``.
THESIS_SHOULDER_MVT = {"male": (54.9, 1.0), "female": (29.2, 1.0)}
THESIS_ELBOW_OFFSET = (0.0, 10.0)  # N·m: elbow MVT = shoulder MVT + U(low, high)
# Without a measured elbow MVT, the mean of the thesis's offset distribution is used.
DEFAULT_ELBOW_OFFSET = 0.5 * (THESIS_ELBOW_OFFSET[0] + THESIS_ELBOW_OFFSET[1])


def _check_sex(sex) -> str:
    if sex not in SEXES:
        raise ValueError(f"sex must be one of {SEXES}, got {sex!r}")
    return sex


@dataclass(frozen=True)
class Segment:
    """A rigid body segment of the arm.

    Parameters
    ----------
    length : float
        Distance from the proximal joint centre to the distal end, m (for the hand: wrist to
        the tip of the middle finger).
    mass : float
        Segment mass, kg (>= 0; a massless segment, zero inertia too, only places its end).
    com : float
        Distance of the centre of mass from the proximal joint along the segment axis, m,
        within ``[0, length]``.
    inertia : tuple of 3 floats
        Principal moments of inertia about the centre of mass, kg·m², about the sagittal
        (anteroposterior), transverse (mediolateral) and longitudinal axes of the segment in
        the anatomical pose (de Leva's three axes).

    Raises
    ------
    ValueError
        If a value is not positive and finite, `com` lies outside the segment, or the
        moments of inertia violate the triangle inequality of a rigid body.
    """

    length: float
    mass: float
    com: float
    inertia: tuple[float, float, float]

    def __post_init__(self) -> None:
        object.__setattr__(self, "length", positive(self.length, "Segment.length"))
        massless = not isinstance(self.mass, bool) and self.mass == 0
        mass = 0.0 if massless else positive(self.mass, "Segment.mass")
        object.__setattr__(self, "mass", mass)
        com = float(self.com)
        if not (math.isfinite(com) and 0.0 <= com <= self.length):
            raise ValueError(
                f"Segment.com must lie within [0, length = {self.length}] m, got {self.com!r}"
            )
        object.__setattr__(self, "com", com)
        inertia = tuple(float(i) for i in np.asarray(self.inertia, dtype=float).ravel())
        if len(inertia) != 3:
            raise ValueError(f"Segment.inertia must be 3 moments, got {self.inertia!r}")
        if massless:
            if any(value != 0.0 for value in inertia):
                raise ValueError("Segment.inertia of a massless segment must be (0, 0, 0)")
            object.__setattr__(self, "inertia", inertia)
            return
        for value in inertia:
            positive(value, "Segment.inertia")
        a, b, c = inertia
        # A physical body satisfies I_a <= I_b + I_c for every permutation.
        if max(inertia) > (a + b + c - max(inertia)) * (1.0 + 1e-12):
            raise ValueError(
                f"Segment.inertia {inertia} is not physical: each moment must not exceed "
                "the sum of the other two"
            )
        object.__setattr__(self, "inertia", inertia)

    @classmethod
    def from_de_leva(cls, sex: str, name: str, body_mass: float, length: float) -> Segment:
        """The segment `name` ("upper_arm", "lower_arm" or "hand") of de Leva (1996).

        Mass is the body-mass fraction times `body_mass`; the centre of mass and the radii of
        gyration are fractions of `length`.

        Examples
        --------
        >>> seg = Segment.from_de_leva("male", "upper_arm", 80.0, 0.2906)
        >>> round(seg.mass, 3), round(seg.com, 4)
        (2.168, 0.1677)
        """
        table = DE_LEVA[_check_sex(sex)]
        if name not in table:
            raise ValueError(f"name must be one of {tuple(table)}, got {name!r}")
        body_mass = positive(body_mass, "body_mass")
        length = positive(length, name)
        row = table[name]
        mass = row["mass"] * body_mass
        inertia = tuple(mass * (r * length) ** 2 for r in row["radii"])
        return cls(length=length, mass=mass, com=row["com"] * length, inertia=inertia)


@dataclass(frozen=True)
class Anthropometry:
    """The parameters of one person's right arm.

    Build it with :meth:`from_de_leva`, :meth:`thesis` or :meth:`sample`; the constructor
    takes the segments directly.

    Parameters
    ----------
    sex : {"male", "female"}
    body_mass : float
        kg.
    upper_arm, lower_arm, hand : Segment
        Shoulder to elbow, elbow to wrist, wrist to fingertip.
    shoulder_mvt : float
        Maximum voluntary torque of the shoulder, N·m: the ``T_max`` of the effort and
        target-load computations, and the cap of each shoulder joint torque.
    elbow_mvt : float
        Maximum voluntary torque of the elbow, N·m.
    hand_extra_mass : float, default 0.0
        A held object (a controller), kg, as a point mass at the hand's centre of mass.

    Raises
    ------
    ValueError
        For an unknown sex, a non-positive mass or torque, or a segment that is not a
        :class:`Segment`.

    Examples
    --------
    >>> a = Anthropometry.thesis()
    >>> round(a.arm_mass, 3), a.shoulder_mvt
    (3.952, 54.9)
    """

    sex: str
    body_mass: float
    upper_arm: Segment
    lower_arm: Segment
    hand: Segment
    shoulder_mvt: float
    elbow_mvt: float
    hand_extra_mass: float = 0.0

    def __post_init__(self) -> None:
        _check_sex(self.sex)
        object.__setattr__(self, "body_mass", positive(self.body_mass, "body_mass"))
        for name in ("upper_arm", "lower_arm", "hand"):
            if not isinstance(getattr(self, name), Segment):
                raise ValueError(
                    f"{name} must be a Segment, got {type(getattr(self, name)).__name__}"
                )
        object.__setattr__(self, "shoulder_mvt", positive(self.shoulder_mvt, "shoulder_mvt"))
        object.__setattr__(self, "elbow_mvt", positive(self.elbow_mvt, "elbow_mvt"))
        extra = self.hand_extra_mass
        if isinstance(extra, bool) or not isinstance(extra, (int, float, np.floating)):
            raise ValueError(f"hand_extra_mass must be a number, got {extra!r}")
        if not (math.isfinite(extra) and extra >= 0.0):
            raise ValueError(f"hand_extra_mass must be finite and >= 0 kg, got {extra!r}")
        object.__setattr__(self, "hand_extra_mass", float(extra))

    @classmethod
    def from_de_leva(
        cls,
        sex: str,
        body_mass: float,
        upper_arm: float,
        lower_arm: float,
        hand: float,
        shoulder_mvt: float,
        elbow_mvt: float | None = None,
        *,
        hand_extra_mass: float = 0.0,
        hand_mass: bool = True,
    ) -> Anthropometry:
        """Segment masses, centres of mass and inertias from de Leva (1996).

        Parameters
        ----------
        sex : {"male", "female"}
        body_mass : float
            kg.
        upper_arm, lower_arm, hand : float
            Segment lengths, m: shoulder to elbow, elbow to wrist, wrist to fingertip.
        shoulder_mvt : float
            N·m.
        elbow_mvt : float, optional
            N·m. Default: ``shoulder_mvt + 5`` N·m, the mean of the thesis's agent
            distribution (elbow MVT = shoulder MVT + U(0, 10) N·m).
        hand_extra_mass : float, default 0.0
            kg, a held object.
        hand_mass : bool, default True
            False leaves the hand's own mass and inertia out (its length still places the
            fingertip): a two-link arm of upper arm and forearm. That reproduces the torque
            magnitudes of Jang et al.'s (2017) analysis library on their recording
            (``docs/arm_mocap.rst``).

        Returns
        -------
        Anthropometry

        References
        ----------
        de Leva, P. (1996). Adjustments to Zatsiorsky-Seluyanov's segment inertia
        parameters. J Biomech 29(9), 1223-1230. doi:10.1016/0021-9290(95)00178-6

        Examples
        --------
        >>> a = Anthropometry.from_de_leva("male", 71.1, 0.275, 0.26, 0.21, 57.2)
        >>> round(a.upper_arm.mass, 4), round(a.hand.com, 4), a.elbow_mvt
        (1.9268, 0.0761, 62.2)
        """
        _check_sex(sex)
        body_mass = positive(body_mass, "body_mass")
        shoulder_mvt = positive(shoulder_mvt, "shoulder_mvt")
        if elbow_mvt is None:
            elbow_mvt = shoulder_mvt + DEFAULT_ELBOW_OFFSET
        segments = {
            name: Segment.from_de_leva(sex, name, body_mass, length)
            for name, length in (("upper_arm", upper_arm), ("lower_arm", lower_arm), ("hand", hand))
        }
        if not hand_mass:
            segments["hand"] = Segment(
                length=segments["hand"].length,
                mass=0.0,
                com=segments["hand"].com,
                inertia=(0.0, 0.0, 0.0),
            )
        return cls(
            sex=sex,
            body_mass=body_mass,
            shoulder_mvt=shoulder_mvt,
            elbow_mvt=elbow_mvt,
            hand_extra_mass=hand_extra_mass,
            **segments,
        )

    @classmethod
    def thesis(cls, sex: str = "male", *, hand_extra_mass: float = 0.0) -> Anthropometry:
        """The thesis's average person (Table 4.2): the means of its agent distribution.

        Body mass 80 kg (male) or 65 kg (female), shoulder MVT 54.9 or 29.2 N·m, elbow MVT
        5 N·m above it, upper arm 29.06 cm, lower arm 29.44 cm, hand 21 cm.
        """
        _check_sex(sex)
        return cls.from_de_leva(
            sex,
            THESIS_BODY_MASS[sex][0],
            THESIS_LENGTHS["upper_arm"],
            THESIS_LENGTHS["lower_arm"],
            THESIS_LENGTHS["hand"],
            THESIS_SHOULDER_MVT[sex][0],
            hand_extra_mass=hand_extra_mass,
        )

    @classmethod
    def sample(cls, rng, sex: str, *, hand_extra_mass: float = 0.0) -> Anthropometry:
        """One agent from the thesis's distribution (Table 4.2).

        Body mass ~ N(80, 1) kg (male) or N(65, 1) kg (female); shoulder MVT ~ N(54.9, 1) or
        N(29.2, 1) N·m; elbow MVT = shoulder MVT + U(0, 10) N·m; the thesis's segment
        lengths. Drawn in that order from `rng`.

        Parameters
        ----------
        rng : numpy.random.Generator or int
            A generator, or a seed for :func:`numpy.random.default_rng`.
        sex : {"male", "female"}

        Examples
        --------
        >>> a = Anthropometry.sample(0, "female")
        >>> 60 < a.body_mass < 70 and a.shoulder_mvt <= a.elbow_mvt <= a.shoulder_mvt + 10
        True
        """
        _check_sex(sex)
        if not isinstance(rng, np.random.Generator):
            rng = np.random.default_rng(rng)
        body_mass = rng.normal(*THESIS_BODY_MASS[sex])
        shoulder = rng.normal(*THESIS_SHOULDER_MVT[sex])
        elbow = shoulder + rng.uniform(*THESIS_ELBOW_OFFSET)
        return cls.from_de_leva(
            sex,
            body_mass,
            THESIS_LENGTHS["upper_arm"],
            THESIS_LENGTHS["lower_arm"],
            THESIS_LENGTHS["hand"],
            shoulder,
            elbow,
            hand_extra_mass=hand_extra_mass,
        )

    @property
    def arm_mass(self) -> float:
        """Mass of the whole arm including a held object, kg."""
        return self.upper_arm.mass + self.lower_arm.mass + self.hand.mass + self.hand_extra_mass

    @property
    def arm_length(self) -> float:
        """Shoulder to fingertip with the arm straight, m."""
        return self.upper_arm.length + self.lower_arm.length + self.hand.length

    @property
    def mvt(self) -> np.ndarray:
        """Torque caps of the four joints (shoulder ×3, elbow), N·m, shape (4,)."""
        return np.array([self.shoulder_mvt] * 3 + [self.elbow_mvt])
