"""hydrolab.plant.packs: the kernels' packed arrays, their layouts generated from the dataclasses.

Known answers: every slot read back by name holds the field it names (values chosen distinct,
so a shifted offset cannot pass); the options array of a hand-written case.
"""

from __future__ import annotations

from dataclasses import fields

import numpy as np

from hydrolab.plant import kernels, lanes
from hydrolab.plant.options import ModelOptions
from hydrolab.plant.packs import OPT, SP, VC, ContactModel, pack_options, unpack_contact
from hydrolab.plant.params import PARAM_NAMES, ServoParams


def test_every_parameter_slot_holds_its_field():
    p = ServoParams()
    vals = {n: getattr(p, n) * (1.0 + 0.01 * i) for i, n in enumerate(PARAM_NAMES)}
    vals["us2"] = -0.5  # signed ones stay valid
    P = p.replace(**vals).to_vector()
    assert SP.size == len(PARAM_NAMES) == P.size
    for n in PARAM_NAMES:
        assert P[getattr(SP, n)] == vals[n], n
    assert SP.unpack(P) == vals


def test_options_array_of_a_hand_written_case():
    opts = ModelOptions(leakage="four-edge", leak_width=3.0, dp_lam=5e4, p2_sign="printed")
    O = pack_options(opts, (0.9, 1e6, 1.5, 0.25), 0.3, 77)
    assert OPT.size == len(fields(ModelOptions)) + 1 + len(fields(ContactModel)) + 2 == O.size
    assert OPT.unpack(O) == {"leakage": 1.0, "leak_width": 3.0, "dp_lam": 5e4, "p2_sign": -1.0,
                             "contact": 1.0, "contact_x_c": 0.9, "contact_k": 1e6,
                             "contact_n": 1.5, "contact_lam": 0.25, "substep_factor": 0.3,
                             "max_substeps": 77.0}
    assert unpack_contact(O) == (0.9, 1e6, 1.5, 0.25)
    np.testing.assert_array_equal(O[:len(fields(ModelOptions))], opts.to_array())
    O0 = pack_options(ModelOptions())
    assert unpack_contact(O0) is None
    assert OPT.unpack(O0)["leakage"] == 0.0 and OPT.unpack(O0)["p2_sign"] == 1.0
    assert lanes.supports(O0) and not lanes.supports(O)


def test_contact_model_object_packs_as_its_tuple():
    c = ContactModel(x_c=0.7, k=2e5, n=1.2, lam=0.1)
    np.testing.assert_array_equal(pack_options(ModelOptions(), c),
                                  pack_options(ModelOptions(), (0.7, 2e5, 1.2, 0.1)))


def test_block_and_cache_layouts_follow_the_parameter_layout():
    assert lanes.BLOCK.size == 7 + SP.size + VC.size and lanes.BLOCK.c == 7 + SP.size
    # the compiled valve cache fills the layout where VC names its entries
    c = kernels.valve_cache(ServoParams().to_vector(), 1e-3)
    assert c.size == VC.size and c[VC.bmax] > 1e8 and c[VC.wh] > 0.0
    assert c[VC.a11] == kernels.valve_transition(ServoParams().zeta, ServoParams().wn, 5e-4)[0]
