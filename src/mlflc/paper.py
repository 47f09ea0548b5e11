"""The numbers printed in Tu & Lee (2004) that mlflc uses, each defined once.

K.-Y. Tu and T.-T. Lee, "Design of a multi-layer fuzzy logic controller using pole
assignment for bipedal walking at varying speeds", J. Chinese Inst. Eng. 27(1):55–68, 2004.
Where a printed number is wrong or missing, ``docs/paper-notes.md`` says what is used
instead (cited as E1, E2, …).
"""

from __future__ import annotations

#: Divisor of the characteristic coefficients, Eq. (30).
NORMALIZATION = 62.8

#: Gait constant ω of Eqs. (5) and (7), 1/s (E2: close to the model's stance frequency).
OMEGA = 3.094

#: De-normalized scaling factors G_1,u, G_2,u, G_3,u of Section VI.1, N·m.
GAINS = (1500.0, 1000.0, 1500.0)

#: Table 1: lengths (m) and masses (kg) of the three links.
ROBOT = {"l1": 0.933, "l2": 0.28, "l3": 0.933, "m1": 12.2, "m2": 49.0, "m3": 12.2}

#: The gait of Sections VI.1 (θm = 30°, T_m = 0.5 s).
THETA_M_DEG = 30.0
STEP_PERIOD = 0.5

#: The paper's designs by their poles (Sections VI.1–VI.2). ``table2_pole_1.0`` is the design
#: the text and Table 2 describe; the coefficients printed in Eq. (31) belong to −1.2 (E4).
DESIGNS = {
    "table2_pole_0.2": (-0.2, -5 + 5j, -5 - 5j, 4.8 + 5j, 4.8 - 5j),
    "table2_pole_1.0": (-1.0, -5 + 5j, -5 - 5j, 4.8 + 5j, 4.8 - 5j),
    "eq31_printed_pole_1.2": (-1.2, -5 + 5j, -5 - 5j, 4.8 + 5j, 4.8 - 5j),
    "fig07_large_error": (-0.1794, -3 + 5j, -3 - 5j, 3 + 5j, 3 - 5j),
    "fig09_small_error": (-0.1794, -6 + 5j, -6 - 5j, 6 + 5j, 6 - 5j),
}
