"""Reading UsdShade inputs the way a renderer does."""

from __future__ import annotations


def input_value(shader_input, fallback=None):
    """The value a ``UsdShade.Input`` receives, else ``fallback``.

    Connections are followed (``GetValueProducingAttributes``: to the Material's
    interface inputs, say), so a stronger opinion on the interface reaches the shader;
    the first attribute with a value wins. An input connected to another shader's
    output (a texture) has no value here. ``shader_input`` may be invalid (an input the
    shader does not author): the result is then ``fallback``.
    """
    if shader_input:
        for attr in shader_input.GetValueProducingAttributes():
            value = attr.Get()
            if value is not None:
                return value
    return fallback
