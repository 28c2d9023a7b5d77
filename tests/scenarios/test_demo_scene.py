"""`lightamp render-scene`: the lit test scene with a visible beam, to a PNG."""


def test_demo_scene_writes_a_png_with_a_visible_beam(gl_ctx, tmp_path):
    import numpy as np
    from PIL import Image

    from lightamp.scenarios.demo_scene import main

    out = main([str(tmp_path / "demo.png"), "--size", "160x120", "--samples", "0"])
    img = np.asarray(Image.open(out)).astype(int)
    assert img.shape == (120, 160, 3)
    assert (img.sum(axis=2) >= 3 * 250).mean() > 0.01   # the amplified pool washes out
    assert img.std() > 10
