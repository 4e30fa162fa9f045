"""The "Skelex" tab of the 3D View sidebar."""
import bpy

from . import operators, rigs, warmup


class _SidebarTab:
    """Where every Skelex panel sits: the 3D View's sidebar, tab "Skelex"."""

    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Skelex"


class SKELEX_PT_main(_SidebarTab, bpy.types.Panel):
    bl_label = "Skelex"

    def draw(self, context):
        layout = self.layout
        obj = context.active_object
        layout.operator("skelex.import_scan", icon="IMPORT")
        col = layout.column()
        col.scale_y = 1.5
        col.enabled = obj is not None and obj.type == "MESH"
        col.operator("skelex.rig_scan", icon="ARMATURE_DATA")
        if operators.RUNNING:
            fraction, text = operators.RUNNING[0].status
            _progress(layout, fraction, text[:1].upper() + text[1:])
            layout.operator("skelex.rig_cancel", icon="CANCEL", text="Cancel (Esc)")
        elif obj is None or obj.type != "MESH":
            layout.label(text="Select a mesh (the scan).", icon="INFO")
        st = warmup.STATE
        if st["state"] == "running":
            _progress(layout, st["fraction"], "Preparing the analysis (first use)…")
        elif st["state"] == "ready":
            took = f" (prepared in {st['seconds']:.0f} s)" if st["prepared"] else ""
            layout.label(text="Analysis ready" + took, icon="CHECKMARK")
        elif st["state"] == "failed":
            for line in _wrap("Preparing the analysis failed; Rig Scan compiles it on first use: "
                              + str(st["error"]), 48):
                layout.label(text=line)
        if st["cache_error"]:
            for line in _wrap(st["cache_error"], 48):
                layout.label(text=line)


def _progress(layout, fraction, text):
    if hasattr(layout, "progress"):  # (Blender 4.0+)
        layout.progress(factor=float(fraction), type="BAR", text=text)
    else:
        layout.label(text=f"{text} ({int(100 * fraction)}%)")


def redraw_while_warming():
    """A ``bpy.app.timers`` function: redraws the sidebars while the warm-up runs."""
    try:
        operators.redraw_sidebars()
    except (AttributeError, RuntimeError):
        pass
    return 0.5 if warmup.busy() else None


class SKELEX_PT_settings(_SidebarTab, bpy.types.Panel):
    bl_label = "Settings"
    bl_parent_id = "SKELEX_PT_main"

    def draw(self, context):
        s = context.scene.skelex
        layout = self.layout
        layout.use_property_split = True
        layout.prop(s, "preset")
        layout.prop(s, "weights")
        layout.prop(s, "max_influences")
        layout.prop(s, "loa")
        layout.prop(s, "proxy_above")
        layout.prop(s, "n_scales")
        layout.prop(s, "old_rig")


def _rig_of(context):
    obj = context.active_object
    if obj is None:
        return None
    if obj.type == "ARMATURE" and obj.get(rigs.RIG_TAG):
        return obj
    if obj.type == "MESH":
        return rigs.find_rig(obj)
    return None


class SKELEX_PT_result(_SidebarTab, bpy.types.Panel):
    bl_label = "Result"
    bl_parent_id = "SKELEX_PT_main"

    def draw(self, context):
        layout = self.layout
        arm = _rig_of(context)
        if arm is None:
            layout.label(text="No Skelex rig on the selection.")
            return
        layout.label(text=f"Rig: {arm.name} ({arm.get('skelex_method', '')})")
        box = layout.box()
        box.label(text="Parts (colour attribute 'skelex_part')")
        grid = box.grid_flow(columns=2, even_columns=True)
        for item in context.scene.skelex_legend:
            row = grid.row(align=True)
            row.prop(item, "color", text="")
            row.label(text=item.label)
        box = layout.box()
        box.label(text="Joint confidence")
        conf = arm.get("skelex_confidence", {})
        for name in conf.keys():
            c = float(conf[name])
            row = box.row()
            row.label(text=name, icon="ERROR" if c < 0.5 else "CHECKMARK")
            row.label(text=f"{c:.2f}")
        warnings = list(arm.get("skelex_warnings", []))
        if warnings:
            box = layout.box()
            box.label(text="Warnings", icon="ERROR")
            for w in warnings:
                for line in _wrap(str(w), 48):
                    box.label(text=line)


def _wrap(text, width):
    words, line, out = text.split(), "", []
    for w in words:
        if len(line) + len(w) + 1 > width and line:
            out.append(line)
            line = w
        else:
            line = (line + " " + w).strip()
    if line:
        out.append(line)
    return out


CLASSES = (SKELEX_PT_main, SKELEX_PT_settings, SKELEX_PT_result)
