"""The Blender glue that is not an operator or a panel (as glTF-Blender-IO's `blender/`).

Settings (`properties`), the scene read into the engine's `Rig` (`scene_rig`), the
preset folders Blender adds (`presets`), the run stored in the .blend (`run_storage`),
the evolution going on meanwhile (`live_run`), keys into Actions (`action_keys`), how
an operator reports a refusal (`refusals`) and the options of Flap's file path properties
(`file_paths`). Of the engine it uses only the seams:
`flap_addon.rig`, `flap_addon.run_record`, `flap_addon.presets` and `flap_addon.errors`.
"""
