# diag_where.py MESH.obj ORACLE H: TEMPORARY (diagnosis, docs/method.md "Where the ellipsoid's error comes from"): the result's signed distance to the ellipsoid (1, 0.7, 0.5), by distance to the nearest datum and by place
import sys, numpy as np
mesh, oracle, h = sys.argv[1], sys.argv[2], float(sys.argv[3])
ax = np.array([1, 0.7, 0.5])
V=[]; F=[]
for l in open(mesh):
    if l.startswith('v '): V.append([float(x) for x in l.split()[1:4]])
    elif l.startswith('f '): F.append([int(x.split('/')[0])-1 for x in l.split()[1:]])
V=np.array(V); 
tris=[]
for f in F:
    for k in range(1,len(f)-1): tris.append([f[0],f[k],f[k+1]])
T=np.array(tris)
A=V[T[:,0]];Bv=V[T[:,1]];C=V[T[:,2]]
c=(A+Bv+C)/3; area=0.5*np.linalg.norm(np.cross(Bv-A,C-A),axis=1)
def sdist(p):
    a2=ax**2
    # t in (-min a2, inf): g(t)=sum a2 p^2/(a2+t)^2 -1 = 0
    lo=-a2.min()+1e-12*np.ones(len(p)); hi=np.full(len(p),10.0)
    for _ in range(200):
        t=(lo+hi)/2
        g=((a2*p**2)/(a2+t[:,None])**2).sum(1)-1
        lo=np.where(g>0,t,lo); hi=np.where(g>0,hi,t)
    x=a2*p/(a2+t[:,None])
    s=np.sign(((p/ax)**2).sum(1)-1)
    return s*np.linalg.norm(p-x,axis=1), x
d,x=sdist(c); d/=h
P=[];R=[]
for l in open(oracle):
    w=l.split()
    if not w or w[0].startswith('#'): continue
    (P if w[0]=='point' else R).append([float(v) for v in w[1:4]])
P=np.array(P); R=np.array(R)
def near(Q): return np.sqrt(((x[:,None,:]-Q[None])**2).sum(2)).min(1)/h
dp=near(P); dr=near(R) if len(R) else np.full(len(x),1e9); dd=np.minimum(dp,dr)
def row(name,m):
    w=area[m]; 
    if w.sum()==0: print(f"{name:28s} empty"); return
    print(f"{name:28s} area {w.sum()/area.sum():5.3f}  rms {np.sqrt((w*d[m]**2).sum()/w.sum()):.3f}  mean {(w*d[m]).sum()/w.sum():+.3f}  out>0.64 {w[d[m]>0.64].sum()/w.sum():.3f}  in<-0.64 {w[d[m]<-0.64].sum()/w.sum():.3f}")
row("all",np.ones(len(d),bool))
for lo,hi in [(0,2),(2,4),(4,8),(8,16),(16,1e9)]:
    row(f"nearest datum {lo}-{hi} vox",(dd>=lo)&(dd<hi))
for lo,hi in [(0,3),(3,1e9)]:
    row(f"nearest point {lo}-{hi}",(dp>=lo)&(dp<hi))
    row(f"nearest ray hit {lo}-{hi}",(dr>=lo)&(dr<hi))
# by where on the ellipsoid: along x (long axis) and z (short)
for lo,hi in [(0,0.5),(0.5,0.8),(0.8,1.01)]:
    row(f"|x| {lo}-{hi}",(abs(x[:,0])>=lo)&(abs(x[:,0])<hi))
for lo,hi in [(0,0.25),(0.25,0.4),(0.4,0.51)]:
    row(f"|z| {lo}-{hi}",(abs(x[:,2])>=lo)&(abs(x[:,2])<hi))
# curvature: Gaussian curvature at x
a,b,cc=ax; K=1/(a*b*cc)**2/(((x/ax**2)**2).sum(1))**2
for lo,hi in [(0,4),(4,10),(10,1e9)]:
    row(f"K {lo}-{hi}",(K>=lo)&(K<hi))
