"""The ten-point body plan shared by the marionette and the dancer references (paper section 3.3, Fig. 5).

Points ``m1..m10`` (index 0..9 here) with the paper's string set
``I_spring = {(2,1), (7,3), (4,2), (8,4)}``: mass ``m_i`` hangs from the string end
``p_j``.  The body plan that fits those indices:

========  ============  =======
point     body part     parent
========  ============  =======
m1        head          m6
m2        left hand     m3
m3        left elbow    m1
m4        right hand    m5
m5        right elbow   m1
m6        pelvis        (root)
m7        left knee     m6
m8        right knee    m6
m9        left foot     m7
m10       right foot    m8
========  ============  =======

Planar coordinates are those of an audience facing the figure: ``x`` to the
audience's right, which is the figure's *left*, and ``z`` up, in metres.  An output
or marker vector of the ten points is point-major: ``(m1x, m1z, m2x, m2z, ...)``,
shape (20,), or as an array (10, 2).
"""

from __future__ import annotations

__all__ = [
    "POINT_NAMES",
    "NUM_POINTS",
    "PARENT",
    "RODS",
    "STRINGS",
    "ROOT",
]

NUM_POINTS = 10

#: names of m1..m10, index 0..9.
POINT_NAMES = (
    "head",
    "left_hand",
    "left_elbow",
    "right_hand",
    "right_elbow",
    "pelvis",
    "left_knee",
    "right_knee",
    "left_foot",
    "right_foot",
)

#: index of the root point (the pelvis, m6).
ROOT = 5

#: parent index of each point (0-based); the root's parent is None.
PARENT = (5, 2, 0, 4, 0, None, 5, 5, 6, 7)

#: the nine rods as (parent, child) 0-based index pairs, in an order where parents come first.
RODS = ((5, 0), (0, 2), (2, 1), (0, 4), (4, 3), (5, 6), (6, 8), (5, 7), (7, 9))

#: the four strings as (point index, string-end index), 0-based: the paper's (2,1), (7,3), (4,2), (8,4).
STRINGS = ((1, 0), (6, 2), (3, 1), (7, 3))
