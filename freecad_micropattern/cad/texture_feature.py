"""Compatibility module: the Texture feature lives in :mod:`.texture.feature`.

``freecad_micropattern.cad.texture_feature.MicroPatternTextureFeature`` is the
proxy's module and class path written into every ``.FCStd`` file that holds a
texture (documents saved by 0.1.0 and later): this module must stay, and keep
re-exporting the class, so those documents open with their proxies.
"""

from .texture.feature import (GROUP, INPUT_GROUP, PROPERTIES, RESULTS_GROUP,  # noqa: F401
                              TYPE, VERSION, MicroPatternTextureFeature, add_properties,
                              apply_spec, base_object, create, is_texture, make_texture,
                              pattern_input, spec_from_object)
