import tordyn

def test_import():
    assert tordyn.Model is not None
