"""Rig Scan settings (a property group on the scene) and the legend items."""
import bpy
from bpy.props import CollectionProperty, EnumProperty, FloatVectorProperty, IntProperty, StringProperty

PRESETS = (
    ("hanim2", "H-Anim 2.0", "ISO/IEC 19774-1:2019 joint names (humanoid_root, l_knee, ...)"),
    ("hanim1", "H-Anim 1.1", "H-Anim 1.1 names (HumanoidRoot, l_ankle, l_wrist)"),
    ("mixamo", "Mixamo", "mixamorig:Hips, mixamorig:LeftUpLeg, ... (retargeting)"),
    ("unreal", "Unreal", "UE mannequin names: pelvis, thigh_l, calf_l, ..."),
    ("rigify", "Rigify", "Rigify meta-rig names: spine, thigh.L, shin.L, ..."),
)


class SkelexLegendItem(bpy.types.PropertyGroup):
    color: FloatVectorProperty(name="Colour", subtype="COLOR", size=4, min=0.0, max=1.0)
    label: StringProperty(name="Part")


class SkelexSettings(bpy.types.PropertyGroup):
    preset: EnumProperty(name="Bone names", items=PRESETS, default="hanim2",
                         description="Naming convention of the armature's bones")
    weights: EnumProperty(
        name="Weights",
        items=(("AUTO", "Bone heat", "Blender's automatic weights; falls back to the Skelex solver when they fail"),
               ("CORE", "Skelex solver", "The Skelex solver: robust on holed, multi-shell scans")),
        default="AUTO")
    max_influences: IntProperty(name="Max influences", default=4, min=1, max=16,
                                description="Keep at most this many bones per vertex")
    loa: EnumProperty(
        name="Level of articulation",
        items=(("LOA1", "LOA-1", "H-Anim LOA-1 joints only (one spine joint, no clavicles)"),
               ("LOA2", "LOA-2 (spine)", "Every joint found: spine, neck and clavicles too")),
        default="LOA2")
    proxy_above: IntProperty(
        name="Proxy weights above", default=60_000, min=0, soft_max=1_000_000,
        description="Meshes with more vertices are weighted on the analysis proxy (fast on large scans; "
                    "bone heat is skipped); 0 = never")
    n_scales: IntProperty(name="Scales", default=0, min=0, max=32,
                          description="Number of analysis scales (Tailor radii); 0 = the method's default")
    old_rig: EnumProperty(
        name="Old rig",
        items=(("KEEP_DISABLED", "Keep disabled",
                "Keep an existing rig that is not Skelex's (e.g. an imported Mixamo one): its Armature "
                "modifiers are disabled, its vertex groups that a new bone's name takes get the suffix .old"),
               ("REMOVE", "Remove",
                "Delete an existing rig's Armature modifiers and bone vertex groups, unparent the mesh; its "
                "armature is deleted too when it deforms nothing else")),
        default="KEEP_DISABLED",
        description="What Rig Scan does with a rig the mesh already has (Skelex's own is always replaced)")


CLASSES = (SkelexLegendItem, SkelexSettings)


def register():
    bpy.types.Scene.skelex = bpy.props.PointerProperty(type=SkelexSettings)


def unregister():
    del bpy.types.Scene.skelex
