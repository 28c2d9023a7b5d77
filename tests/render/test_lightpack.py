"""The light record generated from the kinds' field lists: the GLSL struct and the packed
block agree member by member (offsets and types read back from the compiled lit program;
values read back by a shader); a light's field reaches the block only through its stamp;
the amplifier's output array is what reaches the block."""

import ctypes

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from lightamp.core import DirectionalLight, Head, PointLight, SpotLight, get_profile, presets
from lightamp.render.context import build_program
from lightamp.render.lightpack import (
    LIGHT_BYTES,
    LIGHT_DTYPE,
    LIGHT_GLSL,
    LIGHT_RECORD,
    SHADER_INCLUDES,
    FrameLights,
    eye_space_block,
    pack_lights,
)
from lightamp.scene import FrameLoop, LightNode, Node, Scene

DT = 1 / 60
GL_UNIFORM_TYPE, GL_UNIFORM_OFFSET = 0x8A37, 0x8A3B
GL_FLOAT, GL_FLOAT_VEC3 = 0x1406, 0x8B51
GL_INVALID_INDEX = 0xFFFFFFFF


def _scene():
    scene = Scene()
    heli = scene.add(Node("heli", translation=(0, 20, -30)))
    heli.add(LightNode(presets.helicopter_lamp(name="lamp"))).look_at((0, 1.7, 0))
    scene.add(LightNode(PointLight(position=(0.5, 1.7, -4), name="bulb", gain_d=2.0,
                                   color=(1, 0.6, 0.2), attenuation=(1, 0.2, 0.03))))
    scene.add(LightNode(DirectionalLight(direction=(0.2, -1, 0.1), name="moon",
                                         color=(0.2, 0.2, 0.3), ambient=(0.1, 0.1, 0.1))))
    scene.add(LightNode(SpotLight(position=(-3, 3, -4), direction=(0, -1, 0.2), name="spot",
                                  cutoff=40, exponent=4, ambient=(0.05, 0, 0))))
    return scene


def _gl_function(name, restype, *argtypes):
    """A GL entry point through EGL (moderngl exposes a uniform block's size, not its
    members' offsets)."""
    egl = ctypes.CDLL("libEGL.so.1")
    egl.eglGetProcAddress.restype = ctypes.c_void_p
    egl.eglGetProcAddress.argtypes = [ctypes.c_char_p]
    address = egl.eglGetProcAddress(name.encode())
    assert address, f"no {name}"
    return ctypes.CFUNCTYPE(restype, *argtypes)(address)


def _member_info(prog, names, pname):
    """``glGetActiveUniformsiv(pname)`` of the block members ``names`` of ``prog``."""
    uint_p, int_p = ctypes.POINTER(ctypes.c_uint), ctypes.POINTER(ctypes.c_int)
    indices_of = _gl_function("glGetUniformIndices", None, ctypes.c_uint, ctypes.c_int,
                              ctypes.POINTER(ctypes.c_char_p), uint_p)
    info_of = _gl_function("glGetActiveUniformsiv", None, ctypes.c_uint, ctypes.c_int,
                           uint_p, ctypes.c_uint, int_p)
    n = len(names)
    idx = (ctypes.c_uint * n)()
    indices_of(prog.glo, n, (ctypes.c_char_p * n)(*(s.encode() for s in names)), idx)
    assert GL_INVALID_INDEX not in list(idx), f"a member is not in the program: {names}"
    out = (ctypes.c_int * n)()
    info_of(prog.glo, n, idx, pname, out)
    return list(out)


def test_the_lit_programs_block_has_the_generated_layout(make_renderer, gl_ctx):
    """Offsets, types and block size that the GL compiler gave ``lit.frag``'s Lights block
    are the record's (:data:`LIGHT_DTYPE`), member by member, in forward and deferred."""
    r = make_renderer(16, 16)
    capacity = 8
    for deferred in (False, True):
        prog = r._lit_program(capacity, 1, 16, True, True, False, deferred)
        assert prog["Lights"].size == capacity * LIGHT_BYTES == capacity * LIGHT_DTYPE.itemsize
        names = [f"u_lights[{i}].{f.name}" for i in (0, 1, capacity - 1) for f in LIGHT_RECORD]
        gl_ctx.__enter__()
        offsets = _member_info(prog, names, GL_UNIFORM_OFFSET)
        types = _member_info(prog, names, GL_UNIFORM_TYPE)
        want_offsets = [i * LIGHT_DTYPE.itemsize + LIGHT_DTYPE.fields[f.name][1]
                        for i in (0, 1, capacity - 1) for f in LIGHT_RECORD]
        want_types = [GL_FLOAT_VEC3 if LIGHT_DTYPE.fields[f.name][0].shape == (3,) else GL_FLOAT
                      for _ in range(3) for f in LIGHT_RECORD]
        assert offsets == want_offsets
        assert types == want_types
    # Kinds are explicit flags, not special values of other members.
    assert {"positional", "spot"} <= {f.name for f in LIGHT_RECORD if f.role == "flag"}
    assert all(f"{f.glsl} {f.name};" in LIGHT_GLSL for f in LIGHT_RECORD)


_READBACK_VERT = """#version 330 core
in vec2 in_corner;
void main() { gl_Position = vec4(in_corner, 0.0, 1.0); }
"""


def test_a_shader_reads_back_every_member_as_packed(gl_ctx):
    """A shader with the generated struct writes ``u_lights[i].<member>`` to pixel
    ``(member, i)``: each is the packed value, exactly."""
    scene = _scene()
    head = Head.looking((0, 1.7, 0), (0.1, -0.1, -1))
    FrameLoop(scene, head, presets.helicopter()).step(0.0, DT)
    lights = pack_lights(scene)
    capacity = 8
    block = eye_space_block(lights, get_profile("v8").view(head).view_matrix(), capacity)
    records = np.frombuffer(block, LIGHT_DTYPE)
    m, n = len(LIGHT_RECORD), len(lights)
    cases = "".join(
        f"    if (j == {j}) v = vec4(u_lights[i].{f.name}, {'' if f.size == 3 else '0.0, 0.0, '}"
        f"1.0);\n" for j, f in enumerate(LIGHT_RECORD))
    frag = ("#version 330 core\n" + '#include "light_struct"\n'
            f"layout(std140) uniform Lights {{ Light u_lights[{capacity}]; }};\n"
            "out vec4 f_color;\nvoid main() {\n"
            "    int j = int(gl_FragCoord.x), i = int(gl_FragCoord.y);\n"
            "    vec4 v = vec4(0.0);\n" + cases + "    f_color = v;\n}\n")
    prog = gl_ctx.program(vertex_shader=_READBACK_VERT,
                          fragment_shader=frag.replace('#include "light_struct"\n', LIGHT_GLSL))
    ubo = gl_ctx.buffer(block)
    tex = gl_ctx.texture((m, n), 4, dtype="f4")
    fbo = gl_ctx.framebuffer([tex])
    quad = gl_ctx.buffer(np.array([-1, -1, 1, -1, -1, 1, 1, 1], "f4").tobytes())
    vao = gl_ctx.vertex_array(prog, [(quad, "2f", "in_corner")])
    try:
        fbo.use()
        gl_ctx.viewport = (0, 0, m, n)
        ubo.bind_to_uniform_block(0)
        prog["Lights"].binding = 0
        vao.render(mode=5)                              # TRIANGLE_STRIP
        got = np.frombuffer(fbo.read(components=4, dtype="f4"), np.float32).reshape(n, m, 4)
    finally:
        for obj in (vao, quad, fbo, tex, ubo, prog):
            obj.release()
    assert got[..., 3].all()                            # every pixel was written
    for j, f in enumerate(LIGHT_RECORD):
        want = records[f.name][:n].reshape(n, -1)
        assert_array_equal(got[:, j, :f.size], want, err_msg=f.name)
    # The flags say the kinds: one directional light first, then three positional ones.
    assert_array_equal(records["positional"][:n], [0, 1, 1, 1])
    assert_array_equal(records["spot"][:n], [0, 1, 0, 1])   # lamp, bulb, spot after moon
    assert_array_equal(records["cos_cutoff"][:n][records["spot"][:n] == 0], 0.0)


def test_build_program_includes_only_what_it_is_given(gl_ctx):
    from lightamp.render.context import RenderError
    with pytest.raises(RenderError, match="light_struct"):
        build_program(gl_ctx, "lit.vert", "lit.frag", {"MAX_LIGHTS": 8})
    assert SHADER_INCLUDES["light_struct"] == LIGHT_GLSL


def _block(scene, head, capacity=8):
    view = get_profile("v8").view(head).view_matrix()
    return np.frombuffer(eye_space_block(pack_lights(scene), view, capacity), LIGHT_DTYPE)


def test_a_light_field_reaches_the_block_only_through_its_stamp():
    scene = _scene()
    head = Head.looking((0, 1.7, 0), (0.1, -0.1, -1))
    loop = FrameLoop(scene, head, None)
    loop.step(0.0, DT)
    bulb = scene.find("bulb").light
    before = _block(scene, head).copy()
    slot = 2                                            # moon, lamp, bulb, spot
    assert_array_equal(before["diffuse"][slot], np.float32([1, 0.6, 0.2]))
    # Writes that bypass the stamp are not seen: the block is made from the table.
    stamp = bulb.stamp
    bulb.__dict__["color"] = (0.0, 1.0, 0.0)
    object.__setattr__(bulb, "attenuation", (3.0, 0.0, 0.0))
    assert bulb.stamp == stamp
    assert_array_equal(_block(scene, head), before)
    table = scene.light_table()
    with pytest.raises(ValueError, match="read-only"):
        table.color[2] = (0.0, 0.0, 1.0)
    with pytest.raises(ValueError, match="read-only"):
        table.fields[2, 1] = 0.0
    arrays = table.amplifier_lights()               # the amplifier's view of the same lights
    for write in (lambda: arrays.position.__setitem__(2, (9.0, 9.0, 9.0)),
                  lambda: arrays.geometry.__setitem__((3, 2), 9.0),
                  lambda: arrays.kind.__setitem__(2, 2)):
        with pytest.raises(ValueError, match="read-only"):
            write()
    with pytest.raises(AttributeError, match="through the table"):
        arrays.intensity = np.zeros(len(arrays))
    assert_array_equal(_block(scene, head), before)
    # An assignment stamps the light and reaches the next block (no frame step needed);
    # only that light's record changes.
    bulb.color = (0.0, 0.5, 1.0)
    assert bulb.stamp > stamp
    after = _block(scene, head)
    assert_array_equal(after["diffuse"][slot], np.float32([0.0, 0.5, 1.0]))
    assert_array_equal(after["attenuation"][slot], np.float32([3.0, 0.0, 0.0]))  # read now
    others = np.arange(len(after)) != slot
    assert_array_equal(after[others], before[others])


def test_the_amplifiers_array_is_what_reaches_the_block():
    scene = _scene()
    head = Head.looking((0, 1.7, 0), (0.0, 0.6, -1))
    amp = presets.helicopter()

    class Scaled:                                       # any amplifier: its array is used
        def update(self, lights, head, dt):
            return np.array([7.5, 0.25, 3.0, 1.5])

    for amplifier in (amp, Scaled()):
        loop = FrameLoop(scene, head, amplifier)
        state = loop.step(0.0, DT)
        table = scene.light_table()
        assert_array_equal(table.effective, state.effective)
        assert [n.effective for n in scene.light_nodes()] == state.effective.tolist()
        records = _block(scene, head)
        order = [1, 2, 0, 3]                            # block slots of lamp, bulb, moon, spot
        want = (table.color * state.effective[:, None]).astype(np.float32)
        assert_array_equal(records["diffuse"][order], want)
    # A value written into the table's array reaches the block with no node involved.
    eff = state.effective.copy()
    eff[1] = 9.0
    scene.light_table().set_effective(eff)
    assert_array_equal(_block(scene, head)["diffuse"][2],
                       np.float32(np.array([1, 0.6, 0.2]) * 9.0))
    with pytest.raises(ValueError, match=r"light 1 \('bulb'\): effective"):
        scene.light_table().set_effective([1.0, np.nan, 1.0, 1.0])
    assert scene.light_table().effective[1] == 9.0      # nothing written


def test_every_eyes_blocks_in_one_buffer_are_each_eyes_block():
    """``eye_space_blocks`` (a stereo frame's one write, kept between frames) holds, at
    each eye's stride, exactly that eye's ``eye_space_block``, the gap zero; frame after
    frame as the intensities and the views change; byte for byte what the same lights
    give without what ``pack_lights`` keeps."""
    from lightamp.render.lightpack import eye_space_blocks

    scene = _scene()
    loop = FrameLoop(scene, Head.looking((0, 1.7, 5), (0, -0.1, -1)), presets.helicopter())
    capacity, stride = 8, 8 * LIGHT_BYTES + 48
    for k in range(3):
        loop.head = Head.looking((0.3 * k, 1.7, 5), (0.1 * k, -0.1, -1))
        loop.step(k * DT, DT)
        pack = pack_lights(scene)
        views = np.stack([v.view_matrix() for v in get_profile("quest3").views(loop.head)])
        both = eye_space_blocks(pack, views, capacity, stride)
        assert len(both) == 2 * stride
        unkept = FrameLights(pack.arrays, pack.beams)    # the same lights, nothing kept
        assert eye_space_blocks(unkept, views, capacity, stride) == both
        for e in range(2):
            one = eye_space_block(pack, views[e], capacity)
            assert both[e * stride:e * stride + len(one)] == one
            assert both[e * stride + len(one):(e + 1) * stride] == bytes(48)
    with pytest.raises(ValueError, match="stride"):
        eye_space_blocks(pack, views, capacity, 8 * LIGHT_BYTES - 16)


def test_a_hidden_light_node_is_not_packed_until_shown_again():
    scene = _scene()
    heli = scene.find("heli")                # the beam lamp hangs under the helicopter

    def packed():
        pack = pack_lights(scene)
        return len(pack), [node.light.name for node, _ in pack.beams]

    scene.update(0.0, DT)
    assert packed() == (4, ["lamp"])
    heli.visible = False
    scene.update(DT, DT)
    assert packed() == (3, [])
    heli.visible = True
    scene.update(2 * DT, DT)
    assert packed() == (4, ["lamp"])
