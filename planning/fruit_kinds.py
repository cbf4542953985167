"""The fruit kinds the picking planner knows, by how they are picked.

A module of its own, without imports, so that the command line can name the kinds (its
argument choices and help) without loading the planner.
"""

#: Fruits picked round: the fingers close around the fruit's body.
ROUND_KINDS = ("apple", "citrus", "orange", "peach", "pear", "kiwi", "tomato")
#: Fruits picked by their stem: the cutter closes on the stem (a bunch hangs below it).
STEM_KINDS = ("grape",)
#: Every kind, round ones first.
FRUIT_KINDS = ROUND_KINDS + STEM_KINDS
