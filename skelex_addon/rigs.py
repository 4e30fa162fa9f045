"""The rigs a mesh already has: Skelex's previous one (replaced by Rig Scan) and any other
(an imported Mixamo rig: disabled or removed, :func:`retire_foreign_rig`)."""
import bpy

from ._core import SkelexError

RIG_TAG = "skelex_rig"          # custom property on the armature object
MODIFIER_NAME = "Skelex"
PART_ATTRIBUTE = "skelex_part"
PART_GROUP_PREFIX = "skelex_part."


def _is_ours(mod):
    """Whether the Armature modifier ``mod`` is a Skelex one (its name, or a Skelex armature)."""
    return mod.type == "ARMATURE" and (mod.name == MODIFIER_NAME
                                       or (mod.object is not None and bool(mod.object.get(RIG_TAG))))


def find_rig(obj):
    """The Skelex armature object currently rigging ``obj`` (or None)."""
    for m in obj.modifiers:
        if _is_ours(m) and m.object is not None:
            return m.object
    if obj.parent is not None and obj.parent.type == "ARMATURE" and obj.parent.get(RIG_TAG):
        return obj.parent
    return None


def remove_rig(obj):
    """Remove the previous Skelex rig of ``obj``: armature, its groups, part data, modifier."""
    arm_obj = find_rig(obj)
    bone_names = set()
    if arm_obj is not None:
        bone_names = {b.name for b in arm_obj.data.bones}
    for m in list(obj.modifiers):
        if _is_ours(m):
            obj.modifiers.remove(m)
    for vg in list(obj.vertex_groups):
        if vg.name in bone_names or vg.name.startswith(PART_GROUP_PREFIX):
            obj.vertex_groups.remove(vg)
    attr = obj.data.color_attributes.get(PART_ATTRIBUTE)
    if attr is not None:
        obj.data.color_attributes.remove(attr)
    if arm_obj is not None:
        mw = obj.matrix_world.copy()
        if obj.parent == arm_obj:
            obj.parent = None
            obj.matrix_world = mw
        data = arm_obj.data
        bpy.data.objects.remove(arm_obj, do_unlink=True)
        if data.users == 0:
            bpy.data.armatures.remove(data)


#: What Rig Scan does with a rig that is not Skelex's (``RigSettings.old_rig``).
OLD_RIG_MODES = ("KEEP_DISABLED", "REMOVE")
#: Suffix of the old rig's vertex groups renamed because a new bone has their name.
OLD_GROUP_SUFFIX = ".old"


def foreign_rig(obj):
    """The rig of ``obj`` that is not Skelex's: ``(modifiers, armatures, bone_names)``.

    ``modifiers``: its Armature modifiers that are not Skelex's; ``armatures``: the
    armature objects they use and an armature parent that is not Skelex's;
    ``bone_names``: the set of those armatures' bone names.
    """
    mods = [m for m in obj.modifiers if m.type == "ARMATURE" and not _is_ours(m)]
    arms = []
    for m in mods:
        if m.object is not None and m.object.type == "ARMATURE" and m.object not in arms:
            arms.append(m.object)
    p = obj.parent
    if p is not None and p.type == "ARMATURE" and not p.get(RIG_TAG) and p not in arms:
        arms.append(p)
    bones = set()
    for a in arms:
        bones.update(b.name for b in a.data.bones)
    return mods, arms, bones


def _unparent_keep_world(obj):
    mw = obj.matrix_world.copy()
    obj.parent = None
    obj.parent_type = "OBJECT"
    obj.matrix_world = mw


def _deforms_only(arm, obj):
    """Whether nothing but ``obj`` (and the collections and scenes holding it) uses the
    armature object ``arm``: no other object's modifier, child, constraint or driver."""
    users = bpy.data.user_map(subset=[arm]).get(arm, set())
    return all(u == obj or isinstance(u, (bpy.types.Collection, bpy.types.Scene)) for u in users)


def retire_foreign_rig(obj, new_groups, mode="KEEP_DISABLED"):
    """Make the rig that is not Skelex's stop deforming ``obj`` (the commit, before our groups).

    ``REMOVE``: its Armature modifiers and the vertex groups named after its bones (or
    after a new bone, ``new_groups``) are deleted, the mesh is unparented from its
    armature keeping the world transform, and an armature object that then deforms or
    parents nothing else is deleted too (its action, if any, is kept with a fake user, so
    that it survives saving and can be retargeted).  ``KEEP_DISABLED``: the modifiers
    stay, disabled in the viewport and render; vertex groups whose name a new bone or part
    group takes are renamed with :data:`OLD_GROUP_SUFFIX` (so the new groups get the exact
    bone names; an old modifier enabled again would drive the *new* groups, its own being
    renamed), the armature objects stay.  Either way the mesh is then parented to the
    Skelex rig, so an armature parent of the old rig stops deforming it.

    Returns a list of what was done (for the report), empty when there was no old rig.
    """
    if mode not in OLD_RIG_MODES:
        raise SkelexError(f"unknown old-rig mode '{mode}'; use one of {', '.join(OLD_RIG_MODES)}.")
    mods, arms, bones = foreign_rig(obj)
    new_groups = set(new_groups)
    done = []
    if mode == "REMOVE":
        for m in mods:
            obj.modifiers.remove(m)
        drop = [vg for vg in obj.vertex_groups if vg.name in bones or vg.name in new_groups]
        for vg in drop:
            obj.vertex_groups.remove(vg)
        if obj.parent is not None and obj.parent in arms:
            _unparent_keep_world(obj)
        removed = []
        for a in arms:
            if _deforms_only(a, obj):
                ad = a.animation_data
                if ad is not None and ad.action is not None:
                    ad.action.use_fake_user = True
                data, name = a.data, a.name
                bpy.data.objects.remove(a, do_unlink=True)
                if data.users == 0:
                    bpy.data.armatures.remove(data)
                removed.append(name)
        if mods:
            done.append(f"removed {len(mods)} Armature modifier(s) of the old rig")
        if drop:
            done.append(f"removed {len(drop)} vertex group(s) of the old rig")
        if removed:
            done.append("deleted the old armature " + ", ".join(f"'{n}'" for n in removed))
    else:
        for m in mods:
            m.show_viewport = False
            m.show_render = False
            m.show_in_editmode = False
            m.show_on_cage = False
        renamed = 0
        for vg in list(obj.vertex_groups):
            if vg.name in new_groups:
                vg.name = vg.name + OLD_GROUP_SUFFIX  # (Blender adds .001 if that exists too)
                renamed += 1
        if mods:
            done.append(f"disabled {len(mods)} Armature modifier(s) of the old rig")
        if renamed:
            done.append(f"renamed {renamed} vertex group(s) of the old rig to '<name>{OLD_GROUP_SUFFIX}'")
    return done
