# Converts gait2392_Scale_MarkerSet.xml into the [[marker]] tables of opensim-walk.toml (see its header).
import re, math
import os
x=open(os.path.join(os.path.dirname(os.path.abspath(__file__)), '../../../shared/reference/opensim-walk/gait2392_Scale_MarkerSet.xml')).read()
H_B, H_G = 1.75, 1.80   # bodyload standard model stature; gait2392 unscaled subject (1.8 m, 75 kg)
# bodyload standard model heights above MIDH (m, 1.75 m male): from data/standard-model.toml
XIPH, CERV, HNJ = 0.1465+0.2166, 0.1465+0.2166+0.2434, 0.1465+0.2166+0.2434+0.0977
L_UT, L_HEAD = 0.2434, 0.1465
hip = (-0.0707, -0.0661)           # gait2392 hip centre in pelvis (x, y)
back = (-0.1007, 0.0815)           # gait2392 back joint (torso origin) in pelvis
knee = (-0.0053, -0.396)           # gait2392 knee (tibia origin) in femur at 0 deg (knee spline)
L_TIB = 0.43                       # gait2392 ankle in tibia (0, -0.43, 0)
calcn = (-0.04877, -0.04195, 0.00792)   # calcn origin in talus (talus origin = ankle)
mtp = (0.1788, -0.002, 0.00108)        # toes origin (MTP) in calcn
def lab(v):  # gait2392 axes (x fwd, y up, z right) -> bodyload lab (x fwd, y left, z up)
    return (v[0], -v[2], v[1])
out=[]
for m in re.finditer(r'<Marker name="([^"]*)">(.*?)</Marker>',x,re.S):
    name=m.group(1); body=re.search(r'<body>([^<]*)<',m.group(2)).group(1).strip()
    p=[float(t) for t in re.search(r'<location>([^<]*)<',m.group(2)).group(1).split()]
    side = body[-1] if body[-2:] in ('_r','_l') else ''
    if body=='pelvis':
        seg='pelvis'; L=back[1]-hip[1]
        d=lab((p[0]-hip[0], p[1]-hip[1], p[2])); loc=[c/L for c in d]
        how='pelvis: origin mid-hip (gait2392 hip centres), / gait2392 hip-to-back-joint height %.4f m'%L
    elif body.startswith('femur'):
        seg='thigh_'+side; L=math.hypot(*knee)
        d=lab((p[0]-knee[0], p[1]-knee[1], p[2])); loc=[c/L for c in d]
        how='thigh: origin knee centre, / gait2392 hip-knee %.4f m'%L
    elif body.startswith('tibia'):
        seg='shank_'+side; L=L_TIB
        d=lab((p[0], p[1]+L_TIB, p[2])); loc=[c/L for c in d]
        how='shank: origin ankle centre, / gait2392 knee-ankle %.3f m'%L
    elif body.startswith('calcn'):
        seg='foot_'+side
        zc = 1 if side=='r' else -1
        M=[calcn[i]+mtp[i]*(1 if i<2 else zc) for i in range(3)]  # MTP in talus coords
        P=[calcn[0]+p[0], calcn[1]+p[1], calcn[2]*zc+p[2]]
        d=lab([P[i]-M[i] for i in range(3)])
        a=lab([-M[i] for i in range(3)]); a=(a[0],0.0,a[2]); L=math.hypot(a[0],a[2])
        zf=(a[0]/L,0,a[2]/L); xf=(zf[2],0,-zf[0])
        loc=[(d[0]*xf[0]+d[2]*xf[2])/L, d[1]/L, (d[0]*zf[0]+d[2]*zf[2])/L]
        how='foot: origin MTP, z towards the ankle (sagittal), / gait2392 MTP-ankle %.4f m'%L
    elif body=='torso':
        s=H_B/H_G
        g=lab((p[0]+back[0]-hip[0], p[1]+back[1]-hip[1], p[2]))   # rel. mid-hip, gait2392 size
        g=[c*s for c in g]
        if False:
            seg='head'; loc=[g[0]/L_HEAD, g[1]/L_HEAD, (g[2]-HNJ)/L_HEAD]
            how='head: gait2392 torso point x %.4f, rel. bodyload head-neck joint, / head length'%s
        else:
            seg='upper_trunk'; loc=[g[0]/L_UT, g[1]/L_UT, (g[2]-XIPH)/L_UT]
            how='upper trunk: gait2392 torso point x %.4f (1.75/1.80), rel. bodyload XIPH, / upper-trunk length'%s
    out.append((name,seg,loc,body,p,how))
# Weights (bodyload's choice, see the .toml header): pelvis markers 5, acromia 0.2, Top.Head 0.5.
WEIGHT={'R.ASIS':5.0,'L.ASIS':5.0,'V.Sacral':5.0,'R.Acromium':0.2,'L.Acromium':0.2,'Top.Head':0.5}
for o in out:
    print('[[marker]]\nname = "%s"\nsegment = "%s"\nposition = [%.4f, %.4f, %.4f]\nweight = %s\n# gait2392 %s [%s]; %s\n'%(o[0],o[1],*o[2],WEIGHT.get(o[0],1.0),o[3],', '.join('%g'%c for c in o[4]),o[5]))
