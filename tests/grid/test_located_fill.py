"""The fill past the clicks follows the products it located (issue 9, real photographs)."""

from tests.grid.grid_helpers import ours_on_photo


def test_without_a_template_the_fill_follows_the_wells_the_learned_look_placed():
    # white 96-well plate, the first row clicked, no texture in the first well's patch: the fill
    # looked for each new well on the (warped) lattice alone, and two wells were missed (recall
    # 0.93 before); it now starts from where the accepted neighbours' wells, placed on the
    # learned look's centres, put it
    out = ours_on_photo("wellplate_white", "row")
    assert out.recall >= 0.945
    assert out.precision >= 0.99
