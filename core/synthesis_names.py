"""The names of the synthesis' criteria, apart from :mod:`musclemotion.core.synthesis`.

The command line and the study reader list and check these names; importing the synthesis
package for them would load its numerics (and numpy) when the command line starts. This
module imports nothing.
"""

#: What a synthesis may minimise (:mod:`musclemotion.core.synthesis.criteria` defines each).
CRITERIA = ("muscle-action", "torque", "torque-change", "muscle-work")
#: The criterion of the paper's eq. 30, used unless another is chosen.
DEFAULT_CRITERION = "muscle-action"
