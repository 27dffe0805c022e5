"""Populations of people: stature, body mass and strength to :class:`arm.Anthropometry`.

A population is a list of :class:`Person`: a label, a stature and the arm's
:class:`~arm.Anthropometry`. It is written as a short spec string (the ``--population`` of
``python -m validation layout``), a JSON file, or built in Python:

``thesis:24``
    The Borg study's virtual subjects: the thesis's agent distribution
    (:meth:`arm.Anthropometry.sample`), 22 men and 2 women per 24 (Jang et al.'s mix), seed
    2017. ``thesis:N,seed=S`` changes the count and the seed.
``average-man``, ``average-woman``, ``jang-participant``
    Named people (:data:`NAMED_PEOPLE`).
``male:0.5,stature=p5-p95,mass=p5-p95,n=24,seed=1``
    A sampled population: the fraction of men; stature and body mass as a percentile
    (``p50``), a range of percentiles drawn uniformly (``p5-p95``), a value (``1.75`` m,
    ``70`` kg) or a range of values drawn uniformly (``1.60-1.90``); the count and the seed.
    Percentiles are of :data:`STATURE` and :data:`BODY_MASS` (normal, per sex).
``A+B``
    Several specs joined: ``thesis:24+jang-participant``.

Segment lengths are fractions of stature (de Leva 1996, :data:`LENGTH_RATIOS`); segment
masses, centres of mass and inertias are de Leva's (:meth:`arm.Anthropometry.from_de_leva`).
Strength (shoulder and elbow MVT) is the thesis's distribution for the person's sex
(:data:`arm.THESIS_SHOULDER_MVT`): no published relation of shoulder
strength to stature and body mass was found that could be checked here, so strength does not
follow body size (see ``docs/layouts.rst``).
"""

from __future__ import annotations

import json
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.stats import norm

from arm._anthropometry import (
    SEXES,
    THESIS_ELBOW_OFFSET,
    THESIS_SHOULDER_MVT,
    Anthropometry,
)
from threecc.checks import in_range

#: Segment length / stature: de Leva (1996) Table 1, male means at stature 1741 mm: upper
#: arm (shoulder to elbow joint centre) 281.7 mm, forearm (elbow to wrist joint centre)
#: 268.9 mm, hand (wrist joint centre to the tip of the middle finger, DAC3) 187.9 mm. The
#: hand's ratio, 0.108, agrees with Drillis & Contini's 0.108 H. De Leva's female lengths
#: were not at hand in a form that could be checked; the male ratios serve both sexes.
LENGTH_RATIOS = {"upper_arm": 281.7 / 1741.0, "lower_arm": 268.9 / 1741.0, "hand": 187.9 / 1741.0}
#: Fingertip reach with the arm straight, per metre of stature.
REACH_RATIO = sum(LENGTH_RATIOS.values())

#: Stature (m) of adults, (mean, standard deviation) per sex: the US Army's ANSUR II survey
#: (Gordon et al. 2014). The male mean (1.756 m) agrees with a secondary copy of the survey's
#: summary; the other three numbers are from the report's summary statistics as recalled and
#: were not checked against it here (see docs/layouts.rst).
STATURE = {"male": (1.756, 0.069), "female": (1.629, 0.064)}
#: Body mass (kg) of the same survey, (mean, standard deviation) per sex; the male mean
#: (85.5 kg) agrees with the secondary copy, the rest as for :data:`STATURE`.
BODY_MASS = {"male": (85.5, 14.2), "female": (67.8, 11.3)}
#: Jang et al.'s 24 participants: 22 male and 2 female; their study's seed.
THESIS_MIX = (22, 2)
THESIS_SEED = 2017

#: Named people: sex, body mass (kg), segment lengths (m), shoulder MVT (N·m) and stature
#: (m). The thesis's average man and woman are :meth:`Anthropometry.thesis` (thesis Table
#: 4.2); the thesis gives no stature, so theirs is their arm length over
#: :data:`REACH_RATIO`. Jang et al.'s participant is the recorded person of
#: ``arm/data/jang2017_kinect`` (its README; also ``validation.recorded.PARTICIPANT``), whose
#: stature the recording does not give either: estimated the same way.
NAMED_PEOPLE = ("average-man", "average-woman", "jang-participant")
JANG_PARTICIPANT = {
    "sex": "male",
    "body_mass": 71.1,
    "upper_arm": 0.275,
    "lower_arm": 0.26,
    "hand": 0.21,
    "shoulder_mvt": 57.2,
}


@dataclass(frozen=True)
class Person:
    """One member of a population.

    Parameters
    ----------
    label : str
        How tables and reports name the person (unique within a population).
    anthropometry : arm.Anthropometry
    stature : float
        m; places the eye and the shoulder of a standing person (:mod:`rl.layout`).

    Raises
    ------
    ValueError
        For an empty label, a non-Anthropometry, or a stature outside 1.0 to 2.5 m.
    """

    label: str
    anthropometry: Anthropometry
    stature: float

    def __post_init__(self) -> None:
        if not isinstance(self.label, str) or not self.label:
            raise ValueError(f"Person.label must be a non-empty string, got {self.label!r}")
        if not isinstance(self.anthropometry, Anthropometry):
            raise ValueError(
                "Person.anthropometry must be an arm.Anthropometry, "
                f"got {type(self.anthropometry).__name__}"
            )
        stature = in_range(self.stature, "Person.stature", 1.0, 2.5, "m")
        object.__setattr__(self, "stature", stature)

    @property
    def reach(self) -> float:
        """Shoulder to fingertip with the arm straight, m."""
        return self.anthropometry.arm_length


def from_stature(
    sex: str,
    stature: float,
    body_mass: float,
    shoulder_mvt: float,
    elbow_mvt: float | None = None,
    *,
    label: str | None = None,
) -> Person:
    """A person whose segment lengths are de Leva's fractions of `stature`.

    Parameters
    ----------
    sex : {"male", "female"}
    stature : float
        m, 1.0 to 2.5.
    body_mass : float
        kg, 30 to 200.
    shoulder_mvt, elbow_mvt : float
        N·m (elbow default: shoulder + 5, :meth:`arm.Anthropometry.from_de_leva`).
    label : str, optional

    Examples
    --------
    >>> p = from_stature("male", 1.741, 73.0, 54.9)
    >>> round(p.anthropometry.upper_arm.length, 4), round(p.reach, 4)
    (0.2817, 0.7385)
    """
    if sex not in SEXES:
        raise ValueError(f"sex: must be one of {SEXES}, got {sex!r}")
    stature = in_range(stature, "stature", 1.0, 2.5, "m")
    body_mass = in_range(body_mass, "body_mass", 30.0, 200.0, "kg")
    lengths = {name: ratio * stature for name, ratio in LENGTH_RATIOS.items()}
    anthropometry = Anthropometry.from_de_leva(
        sex, body_mass, shoulder_mvt=shoulder_mvt, elbow_mvt=elbow_mvt, **lengths
    )
    label = label or f"{sex} {stature:.2f} m {body_mass:.0f} kg"
    return Person(label, anthropometry, stature)


def named(name: str) -> Person:
    """One of :data:`NAMED_PEOPLE`.

    Examples
    --------
    >>> named("jang-participant").anthropometry.body_mass
    71.1
    """
    if name in ("average-man", "average-woman"):
        a = Anthropometry.thesis("male" if name == "average-man" else "female")
    elif name == "jang-participant":
        a = Anthropometry.from_de_leva(**JANG_PARTICIPANT)
    else:
        raise ValueError(f"unknown person {name!r}; named people: {', '.join(NAMED_PEOPLE)}")
    return Person(name, a, a.arm_length / REACH_RATIO)


def thesis_population(n: int = 24, seed: int = THESIS_SEED) -> list[Person]:
    """`n` agents of the thesis's distribution, in Jang et al.'s mix of 22 men to 2 women.

    Drawn as :func:`validation.protocol.draw_subjects` draws them (men first, then women, from
    one generator seeded `seed`), so ``thesis_population(24)`` holds the Borg study's people.
    """
    n = _count(n, "n")
    n_female = round(n * THESIS_MIX[1] / sum(THESIS_MIX))
    rng = np.random.default_rng(_seed(seed))
    people = []
    for k, sex in enumerate(["male"] * (n - n_female) + ["female"] * n_female):
        a = Anthropometry.sample(rng, sex)
        people.append(Person(f"thesis-{k + 1:02d} ({sex})", a, a.arm_length / REACH_RATIO))
    return people


def _count(value, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 1 <= value:
        raise ValueError(f"{name}: must be an integer >= 1, got {value!r}")
    if value > 10_000:
        raise ValueError(f"{name}: must be at most 10000, got {value}")
    return int(value)


def _seed(value) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ValueError(f"seed: must be an integer >= 0, got {value!r}")
    return int(value)


@dataclass(frozen=True)
class Draw:
    """How one quantity is drawn: a fixed value or a uniform range, in percentiles or units.

    Parameters
    ----------
    low, high : float
        The range (equal for a fixed value).
    percentile : bool
        True: `low` and `high` are percentiles (0 to 100, exclusive) of the reference
        distribution; False: values in the quantity's unit.
    """

    low: float
    high: float
    percentile: bool

    @classmethod
    def parse(cls, text: str, name: str) -> Draw:
        """``p50``, ``p5-p95``, ``1.75`` or ``1.60-1.90``."""
        match = re.fullmatch(
            r"\s*(p?)(\d+(?:\.\d*)?)\s*(?:-\s*(p?)(\d+(?:\.\d*)?))?\s*", text or ""
        )
        if match is None:
            raise ValueError(
                f"{name}: must be a percentile (p50), a percentile range (p5-p95), a value or "
                f"a range of values (1.60-1.90), got {text!r}"
            )
        p_low, low, p_high, high = match.groups()
        if high is not None and bool(p_low) != bool(p_high):
            raise ValueError(f"{name}: both ends must be percentiles or both values, got {text!r}")
        low = float(low)
        high = low if high is None else float(high)
        if high < low:
            raise ValueError(f"{name}: the range must run low to high, got {text!r}")
        percentile = bool(p_low)
        if percentile and not (0.0 < low and high < 100.0):
            raise ValueError(f"{name}: percentiles must be above 0 and below 100, got {text!r}")
        return cls(low, high, percentile)

    def sample(self, rng: np.random.Generator, reference: tuple[float, float]) -> float:
        """One value: uniform over the range, through the normal `reference` for percentiles."""
        x = self.low if self.low == self.high else rng.uniform(self.low, self.high)
        return float(norm.ppf(x / 100.0, *reference)) if self.percentile else float(x)

    def range(self, reference: tuple[float, float]) -> tuple[float, float]:
        """The lowest and highest value :meth:`sample` can give, in the quantity's unit."""
        if not self.percentile:
            return (float(self.low), float(self.high))
        return tuple(float(norm.ppf(x / 100.0, *reference)) for x in (self.low, self.high))


@dataclass(frozen=True)
class PopulationSpec:
    """A sampled population (the ``male:...`` spec of the module docstring).

    Parameters
    ----------
    male : float
        Fraction of men, 0 to 1; the count of men is ``round(male * n)``.
    stature, mass : Draw
        Stature (m) and body mass (kg), each drawn independently (their correlation in real
        populations is left out).
    n : int
    seed : int
    """

    male: float = 0.5
    stature: Draw = Draw(5.0, 95.0, True)
    mass: Draw = Draw(5.0, 95.0, True)
    n: int = 24
    seed: int = 0

    def people(self) -> list[Person]:
        """The population: men first, then women; per person stature, mass, then strength."""
        male = in_range(self.male, "male", 0.0, 1.0, "(fraction)")
        n = _count(self.n, "n")
        rng = np.random.default_rng(_seed(self.seed))
        n_male = round(male * n)
        sexes = ["male"] * n_male + ["female"] * (n - n_male)
        return [self._person(rng, sex, f"p{k + 1:02d}", k + 1) for k, sex in enumerate(sexes)]

    def sample_person(self, rng: np.random.Generator, sex: str | None = None) -> Person:
        """One person drawn from `rng`: the sex (men with probability `male`), then as
        :meth:`people` draws each person. `n` and `seed` play no part.

        Parameters
        ----------
        rng : numpy.random.Generator
        sex : {None, "male", "female"}
            Given: no sex is drawn.

        Examples
        --------
        >>> spec = body_distribution("male:1,stature=1.70-1.80,mass=70")
        >>> p = spec.sample_person(np.random.default_rng(0))
        >>> p.anthropometry.sex, 1.70 <= p.stature <= 1.80, p.anthropometry.body_mass
        ('male', True, 70.0)
        """
        if sex is None:
            male = in_range(self.male, "male", 0.0, 1.0, "(fraction)")
            sex = "male" if rng.random() < male else "female"
        elif sex not in SEXES:
            raise ValueError(f"sex: must be one of {SEXES}, got {sex!r}")
        return self._person(rng, sex, "drawn", 0)

    def _person(self, rng: np.random.Generator, sex: str, label: str, number: int) -> Person:
        stature = self.stature.sample(rng, STATURE[sex])
        mass = self.mass.sample(rng, BODY_MASS[sex])
        if not (1.0 <= stature <= 2.5 and 30.0 <= mass <= 200.0):
            who = f"person {number}" if number else "a drawn person"
            raise ValueError(
                f"{who}: stature {stature:.2f} m or body mass {mass:.0f} kg outside "
                "1.0 to 2.5 m and 30 to 200 kg; narrow the ranges"
            )
        shoulder = rng.normal(*THESIS_SHOULDER_MVT[sex])
        elbow = shoulder + rng.uniform(*THESIS_ELBOW_OFFSET)
        label = f"{label} ({sex}, {stature:.2f} m, {mass:.0f} kg)"
        return from_stature(sex, stature, mass, shoulder, elbow, label=label)

    def ranges(self, sex: str) -> dict[str, tuple[float, float]]:
        """The range of stature (m) and body mass (kg) this spec draws people of `sex` from.

        Examples
        --------
        >>> body_distribution("male:0.5,stature=1.60-1.90,mass=p50").ranges("male")
        {'stature': (1.6, 1.9), 'body_mass': (85.5, 85.5)}
        """
        return {
            "stature": self.stature.range(STATURE[sex]),
            "body_mass": self.mass.range(BODY_MASS[sex]),
        }


def body_distribution(spec: str) -> PopulationSpec:
    """The distribution of a sampled-population spec without its count and seed.

    This is how a training environment states the bodies it draws, one per episode
    (``rl.PointingEnv(bodies=...)``): ``male:F,stature=...,mass=...`` as in the module
    docstring, without ``n`` and ``seed`` (the episode's generator draws).

    Raises
    ------
    ValueError
        For any other spec, naming what is allowed.

    Examples
    --------
    >>> body_distribution("male:0.5,stature=p5-p95").mass
    Draw(low=5.0, high=95.0, percentile=True)
    """
    if not isinstance(spec, str):
        raise ValueError(
            f"bodies: must be a spec string 'male:F,stature=...,mass=...', got {spec!r}"
        )
    head, _, rest = spec.strip().partition(",")
    kind, colon, value = head.partition(":")
    fields = _fields(rest, spec)
    if kind != "male" or not colon or set(fields) - {"stature", "mass"}:
        raise ValueError(
            f"bodies: {spec!r} is not a distribution of bodies; use "
            "'male:F,stature=...,mass=...' (fraction of men F, stature and mass as percentiles "
            "p5-p95 or values 1.60-1.90; no n or seed)"
        )
    return _population_spec(spec, value, fields)


def parse_population(spec: str) -> list[Person]:
    """People from a spec string or a JSON file (see the module docstring).

    Parameters
    ----------
    spec : str
        ``thesis:24``, a named person, ``male:0.5,stature=p5-p95,n=24,seed=1``, several of
        these joined by ``+``, or the path of a JSON file (``.json``).

    Returns
    -------
    list of Person

    Raises
    ------
    ValueError
        Naming the part of the spec that is wrong and what it allows.

    Examples
    --------
    >>> [p.label for p in parse_population("average-man+jang-participant")]
    ['average-man', 'jang-participant']
    >>> len(parse_population("male:0.5,stature=p5-p95,n=6,seed=1"))
    6
    """
    if not isinstance(spec, str) or not spec.strip():
        raise ValueError("population: must be a non-empty spec, e.g. 'thesis:24'")
    if spec.strip().endswith(".json"):
        return read_population(spec.strip())
    people = []
    for part in spec.split("+"):
        people += _parse_part(part.strip())
    return _unique_labels(people)


def _parse_part(part: str) -> list[Person]:
    if part in NAMED_PEOPLE:
        return [named(part)]
    head, _, rest = part.partition(",")
    kind, colon, value = head.partition(":")
    fields = _fields(rest, part)
    if kind == "thesis" and colon:
        unknown = set(fields) - {"seed"}
        if unknown:
            raise ValueError(
                f"population {part!r}: thesis:N takes only seed=, got {sorted(unknown)}"
            )
        n = _integer(value, f"population {part!r}: thesis:N")
        seed = _integer(fields.get("seed", str(THESIS_SEED)), f"population {part!r}: seed")
        return thesis_population(n, seed)
    if kind == "male" and colon:
        unknown = set(fields) - {"stature", "mass", "n", "seed"}
        if unknown:
            raise ValueError(
                f"population {part!r}: unknown field(s) {sorted(unknown)}; allowed: stature, "
                "mass, n, seed"
            )
        spec = _population_spec(
            part,
            value,
            fields,
            n=_integer(fields.pop("n", "24"), f"population {part!r}: n"),
            seed=_integer(fields.pop("seed", "0"), f"population {part!r}: seed"),
        )
        try:
            return spec.people()
        except ValueError as error:
            raise ValueError(f"population {part!r}: {error}") from None
    raise ValueError(
        f"population: unknown spec {part!r}; use thesis:N, {', '.join(NAMED_PEOPLE)}, "
        "male:F,stature=...,mass=...,n=N,seed=S or a .json file"
    )


def _population_spec(part: str, male: str, fields: dict[str, str], **counts) -> PopulationSpec:
    """A PopulationSpec from the fraction of men and the stature and mass fields of `part`."""
    try:
        fraction = float(male)
    except ValueError:
        raise ValueError(
            f"population {part!r}: male: must be a fraction 0 to 1, got {male!r}"
        ) from None
    return PopulationSpec(
        male=in_range(fraction, f"population {part!r}: male", 0.0, 1.0, "(fraction)"),
        stature=Draw.parse(fields.get("stature", "p5-p95"), f"population {part!r}: stature"),
        mass=Draw.parse(fields.get("mass", "p5-p95"), f"population {part!r}: mass"),
        **counts,
    )


def _fields(text: str, part: str) -> dict[str, str]:
    fields = {}
    for item in filter(None, (s.strip() for s in text.split(","))):
        key, eq, value = item.partition("=")
        if not eq or not key.strip():
            raise ValueError(f"population {part!r}: expected key=value, got {item!r}")
        fields[key.strip()] = value.strip()
    return fields


def _integer(text: str, name: str) -> int:
    try:
        value = int(text)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: must be an integer, got {text!r}") from None
    if value < 0:
        raise ValueError(f"{name}: must be >= 0, got {value}")
    return value


def _unique_labels(people: list[Person]) -> list[Person]:
    seen: dict[str, int] = {}
    out = []
    for person in people:
        count = seen.get(person.label, 0)
        seen[person.label] = count + 1
        label = person.label if count == 0 else f"{person.label} #{count + 1}"
        out.append(Person(label, person.anthropometry, person.stature))
    return out


def read_population(path: str | Path) -> list[Person]:
    """People from a JSON file, parsed as data.

    The file holds an object with ``"population"`` (a spec string, optional) and/or
    ``"people"``: a list of objects with ``sex``, ``stature`` (m), ``body_mass`` (kg),
    optional ``shoulder_mvt`` and ``elbow_mvt`` (N·m; default: the thesis's mean for the
    sex, and shoulder + 5) and ``label``.

    Raises
    ------
    ValueError
        If the file is missing or not JSON, or a field is wrong (the message names it, e.g.
        ``people[2].stature``).
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"population file not found: {path}")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ValueError(f"{path}: not JSON: {error}") from None
    if not isinstance(data, Mapping):
        raise ValueError(f"{path}: must hold a JSON object with 'population' and/or 'people'")
    unknown = set(data) - {"population", "people", "description"}
    if unknown:
        raise ValueError(
            f"{path}: unknown key(s) {sorted(unknown)}; allowed: population, people, description"
        )
    people: list[Person] = []
    if "population" in data:
        if not isinstance(data["population"], str) or data["population"].endswith(".json"):
            raise ValueError(f"{path}: population: must be a spec string such as 'thesis:24'")
        people += parse_population(data["population"])
    entries = data.get("people", [])
    if not isinstance(entries, Sequence) or isinstance(entries, str):
        raise ValueError(f"{path}: people: must be a list of objects")
    allowed = {"label", "sex", "stature", "body_mass", "shoulder_mvt", "elbow_mvt"}
    for k, entry in enumerate(entries):
        where = f"{path}: people[{k}]"
        if not isinstance(entry, Mapping):
            raise ValueError(f"{where}: must be an object")
        unknown = set(entry) - allowed
        if unknown:
            raise ValueError(
                f"{where}: unknown key(s) {sorted(unknown)}; allowed: {sorted(allowed)}"
            )
        for key in ("sex", "stature", "body_mass"):
            if key not in entry:
                raise ValueError(f"{where}.{key}: missing")
        sex = entry["sex"]
        if sex not in SEXES:
            raise ValueError(f"{where}.sex: must be one of {SEXES}, got {sex!r}")
        shoulder = entry.get("shoulder_mvt", THESIS_SHOULDER_MVT[sex][0])
        shoulder = in_range(shoulder, f"{where}.shoulder_mvt", 5.0, 300.0, "N·m")
        elbow = entry.get("elbow_mvt")
        if elbow is not None:
            elbow = in_range(elbow, f"{where}.elbow_mvt", 5.0, 300.0, "N·m")
        label = entry.get("label")
        if label is not None and (not isinstance(label, str) or not label):
            raise ValueError(f"{where}.label: must be a non-empty string")
        try:
            person = from_stature(
                sex, entry["stature"], entry["body_mass"], shoulder, elbow, label=label
            )
        except ValueError as error:
            raise ValueError(f"{where}.{error}") from None
        people.append(person)
    if not people:
        raise ValueError(f"{path}: holds no people")
    return _unique_labels(people)


__all__ = [
    "BODY_MASS",
    "LENGTH_RATIOS",
    "NAMED_PEOPLE",
    "REACH_RATIO",
    "STATURE",
    "Draw",
    "Person",
    "PopulationSpec",
    "from_stature",
    "named",
    "parse_population",
    "read_population",
    "thesis_population",
]
